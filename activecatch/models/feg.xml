<!--
  One Fast Eye Gimbal (FEG) with its camera, ceiling mount (2.1.2, 3.1.1, eq. 3.5).
  The scene attaches two copies with prefixes feg1_ and feg2_.

  Frame of the body "base": the FEG frame's axes (x along the baseline toward
  camera 1, y forward, z up), origin at the centre of rotation.
  - tilt: first axis, horizontal along the baseline (+x), +/-90 deg; positive looks up.
  - pan:  second axis, the camera's up axis after tilting (+z of the yoke), +/-45 deg;
          positive turns the line of sight toward -x (ERRATA on eqs. 3.20-3.25).
  - camera: 0.45 kg (2.1.2) with its centre of mass d = 0.02 m forward of the pan
    axis (choose), so that the gravity torques have the form of eq. 3.5.
  Sources of every number: models/README.md.
-->
<mujoco model="feg">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="feg">
      <joint damping="0.002" frictionloss="0.004" armature="0.0001" actuatorfrcrange="-0.5 0.5"/>
      <geom contype="0" conaffinity="0" group="1" density="0"/>
      <motor ctrlrange="-0.5 0.5" ctrllimited="true"/>
    </default>
  </default>

  <asset>
    <material name="feg_metal" rgba="0.55 0.56 0.6 1" specular="0.4"/>
    <material name="feg_dark" rgba="0.08 0.08 0.09 1"/>
    <material name="feg_lens" rgba="0.1 0.12 0.2 1" specular="0.9"/>
  </asset>

  <worldbody>
    <body name="base" childclass="feg">
      <geom name="base_plate" type="box" size="0.05 0.04 0.008" pos="0 0 0.07" material="feg_metal"/>
      <geom name="base_arm1" type="box" size="0.006 0.02 0.035" pos="0.05 0 0.035" material="feg_metal"/>
      <geom name="base_arm2" type="box" size="0.006 0.02 0.035" pos="-0.05 0 0.035" material="feg_metal"/>
      <body name="yoke">
        <joint name="tilt" type="hinge" axis="1 0 0" range="-1.5708 1.5708"/>
        <!-- m1 and I22 of eq. 3.2 (choose): a light aluminium yoke -->
        <inertial pos="0 0 0" mass="0.25" diaginertia="0.00012 0.00010 0.00010"/>
        <geom name="yoke_top" type="box" size="0.012 0.012 0.004" pos="0 0 0.045" material="feg_metal"/>
        <geom name="yoke_bottom" type="box" size="0.012 0.012 0.004" pos="0 0 -0.045" material="feg_metal"/>
        <body name="camera">
          <joint name="pan" type="hinge" axis="0 0 1" range="-0.7854 0.7854"/>
          <!-- m2 = 0.45 kg at d = 0.02 m forward; cylinder along y (J22 = J33 about the COM) -->
          <inertial pos="0 0.02 0" mass="0.45" diaginertia="0.00064 0.00020 0.00064"/>
          <geom name="body" type="box" size="0.028 0.04 0.03" pos="0 -0.01 0" material="feg_dark"/>
          <geom name="lens" type="cylinder" size="0.025 0.03" pos="0 0.06 0" zaxis="0 1 0" material="feg_dark"/>
          <geom name="glass" type="cylinder" size="0.02 0.001" pos="0 0.0905 0" zaxis="0 1 0" material="feg_lens"/>
          <!-- focal point at the centre of rotation; mounting offsets (A.4) move this camera -->
          <camera name="cam" pos="0 0 0" xyaxes="1 0 0 0 0 1"
                  resolution="256 240" focalpixel="1463.047 1828.808" sensorsize="0.00256 0.0024"/>
          <site name="camera_site" pos="0 0 0" size="0.004" group="4"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- torque mode: the stack computes motor torques -->
    <motor name="tilt_motor" joint="tilt" class="feg"/>
    <motor name="pan_motor" joint="pan" class="feg"/>
    <!-- servo mode: the 2 kHz low-level PD (2.2) on set points from the 400 Hz layer;
         gains are set at run time (zero = off). The joints' actuatorfrcrange caps the
         sum of motor, P and D at the motor's limit. -->
    <position name="tilt_servo_p" joint="tilt" kp="0" ctrllimited="false"/>
    <position name="pan_servo_p" joint="pan" kp="0" ctrllimited="false"/>
    <velocity name="tilt_servo_d" joint="tilt" kv="0" ctrllimited="false"/>
    <velocity name="pan_servo_d" joint="pan" kv="0" ctrllimited="false"/>
  </actuator>

  <sensor>
    <jointpos name="tilt_pos" joint="tilt"/>
    <jointpos name="pan_pos" joint="pan"/>
  </sensor>
</mujoco>
