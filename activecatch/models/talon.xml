<!--
  The Talon wrist/hand (2.1.3): a forearm (supination/pronation) joint and two
  independently driven aluminium fingers. Body "base" is fixed 0.30 m along the
  WAM's forearm (frame 4 z); the grasp centre, where the ball sits when held,
  is the WAM end point 0.16196 m beyond it.
  Fingers close in the x-z plane of the palm: finger1 on +x, finger2 on -x.
  Finger angle 0 = closed, positive = open (each opens ~70 deg, 2.1.3).
  The finger tips bend inward so that a closed hand cages the ball.
-->
<mujoco model="talon">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="talon">
      <geom contype="2" conaffinity="0" group="2" material="talon_alu" density="0"
            condim="4" friction="1.0 0.02 0.002" solref="0.004 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>

  <asset>
    <material name="talon_alu" rgba="0.72 0.74 0.78 1" specular="0.6" shininess="0.6"/>
    <material name="talon_dark" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="talon">
      <body name="palm">
        <joint name="forearm" type="hinge" axis="0 0 1" range="-1.5708 1.5708" damping="0.01" frictionloss="0.02" armature="0.0005" actuatorfrcrange="-2 2"/>
        <inertial pos="0 0 0.05" mass="0.35" diaginertia="0.0004 0.0004 0.0002"/>
        <geom name="housing" type="cylinder" size="0.034 0.045" pos="0 0 0.045" material="talon_dark"/>
        <geom name="palm_plate" type="box" size="0.045 0.02 0.005" pos="0 0 0.095"/>
        <body name="finger1_link" pos="0.035 0 0.10">
          <joint name="finger1" type="hinge" axis="0 1 0" range="-0.35 1.6" damping="0.005" frictionloss="0.01" armature="0.0002" actuatorfrcrange="-0.6 0.6"/>
          <inertial pos="0 0 0.05" mass="0.05" diaginertia="0.00005 0.00005 0.000005"/>
          <geom name="finger1_proximal" type="box" size="0.004 0.015 0.0425" pos="0 0 0.0425"/>
          <geom name="finger1_tip" type="box" size="0.004 0.015 0.016" pos="-0.0123 0 0.0953" euler="0 -0.8727 0"/>
        </body>
        <body name="finger2_link" pos="-0.035 0 0.10">
          <joint name="finger2" type="hinge" axis="0 -1 0" range="-0.35 1.6" damping="0.005" frictionloss="0.01" armature="0.0002" actuatorfrcrange="-0.6 0.6"/>
          <inertial pos="0 0 0.05" mass="0.05" diaginertia="0.00005 0.00005 0.000005"/>
          <geom name="finger2_proximal" type="box" size="0.004 0.015 0.0425" pos="0 0 0.0425"/>
          <geom name="finger2_tip" type="box" size="0.004 0.015 0.016" pos="0.0123 0 0.0953" euler="0 0.8727 0"/>
        </body>
        <site name="grasp_centre" pos="0 0 0.16196" size="0.005" group="4"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="forearm_motor" joint="forearm" ctrlrange="-2 2"/>
    <motor name="finger1_motor" joint="finger1" ctrlrange="-0.6 0.6"/>
    <motor name="finger2_motor" joint="finger2" ctrlrange="-0.6 0.6"/>
    <!-- servo mode: the 2 kHz low-level PD (2.2), gains set at run time (zero = off) -->
    <position name="forearm_servo_p" joint="forearm" kp="0" ctrllimited="false"/>
    <position name="finger1_servo_p" joint="finger1" kp="0" ctrllimited="false"/>
    <position name="finger2_servo_p" joint="finger2" kp="0" ctrllimited="false"/>
    <velocity name="forearm_servo_d" joint="forearm" kv="0" ctrllimited="false"/>
    <velocity name="finger1_servo_d" joint="finger1" kv="0" ctrllimited="false"/>
    <velocity name="finger2_servo_d" joint="finger2" kv="0" ctrllimited="false"/>
  </actuator>
</mujoco>
