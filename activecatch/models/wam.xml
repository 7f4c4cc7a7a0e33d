<!--
  The 4-joint Whole Arm Manipulator (2.1.1) with the Talon hand attached (2.1.3).
  Kinematics are exactly the standard-DH Table B.1: each link body is DH frame
  i-1 turned by the joint about its z axis; the constant part Tz(d) Tx(a) Rx(alpha)
  of each DH row places the next body. Joint value = DH theta, no offsets, so
  q = 0 points the arm straight up. The end point (site wam_endpoint) is
  h17 = 0.46196 m along z of frame 4 (B.2).
  Masses: Barrett's published 4-DOF WAM link masses. Centres of mass and inertia
  tensors: approximated from each link's shape (see models/README.md).
  Included by scene.xml; its world position is that of DH frame 0 (site wam_base).
-->
<mujoco model="wam">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="wam">
      <geom contype="2" conaffinity="0" group="2" material="wam_white" density="0"/>
      <default class="wam_visual">
        <geom contype="0" conaffinity="0" group="1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="wam_white" rgba="0.82 0.82 0.80 1" specular="0.3"/>
    <material name="wam_grey" rgba="0.35 0.36 0.38 1" specular="0.3"/>
    <model name="talon" file="talon.xml"/>
  </asset>

  <worldbody>
    <!-- yawed half a turn: the thrower stands on the WAM frame's -x side (config.RoomLayout.wam_yaw) -->
    <body name="wam_pedestal" pos="0 0 0.60" quat="0 0 0 1">
      <geom name="wam_pedestal_column" class="wam_visual" type="cylinder" size="0.07 0.175" pos="0 0 -0.425" material="wam_grey"/>
      <geom name="wam_pedestal_foot" class="wam_visual" type="cylinder" size="0.2 0.01" pos="0 0 -0.59" material="wam_grey"/>
      <site name="wam_base" pos="0 0 0" size="0.01" group="4"/>
      <!-- DH frame 0 -->
      <body name="wam_link1" childclass="wam">
        <joint name="wam_j1" type="hinge" axis="0 0 1" range="-2.6 2.6" damping="0.5" frictionloss="1.0" armature="0.0135"/>
        <inertial pos="-0.02 0 -0.14" mass="10.77" diaginertia="0.12 0.12 0.072"/>
        <geom name="wam_link1_housing" type="cylinder" size="0.09 0.13" pos="0 0 -0.2"/>
        <!-- frame 1 = Rx(+pi/2) -->
        <body name="wam_link2" quat="0.70710678 0.70710678 0 0">
          <joint name="wam_j2" type="hinge" axis="0 0 1" range="-2.0 2.0" damping="0.5" frictionloss="1.0" armature="0.0135"/>
          <inertial pos="0 0 0" mass="3.87" diaginertia="0.022 0.022 0.018"/>
          <geom name="wam_link2_shoulder" type="sphere" size="0.08"/>
          <!-- frame 2 = Rx(-pi/2) -->
          <body name="wam_link3" quat="0.70710678 -0.70710678 0 0">
            <joint name="wam_j3" type="hinge" axis="0 0 1" range="-2.8 2.8" damping="0.2" frictionloss="0.5" armature="0.0094"/>
            <inertial pos="0 0 0.28" mass="1.80" diaginertia="0.046 0.046 0.0018"/>
            <geom name="wam_link3_upper_arm" type="capsule" fromto="0 0 0.09 0 0 0.50" size="0.045"/>
            <geom name="wam_link3_elbow" type="cylinder" size="0.04 0.04" pos="0.04064 0 0.5588" quat="0.70710678 0.70710678 0 0" material="wam_grey"/>
            <!-- frame 3 = Tz(h3) Tx(a3) Rx(+pi/2) -->
            <body name="wam_link4" pos="0.04064 0 0.5588" quat="0.70710678 0.70710678 0 0">
              <joint name="wam_j4" type="hinge" axis="0 0 1" range="-0.9 3.1" damping="0.1" frictionloss="0.3" armature="0.006"/>
              <inertial pos="-0.02794 0.13 0" mass="1.07" diaginertia="0.012 0.0007 0.012"/>
              <!-- frame 4 = Tx(a17) Rx(-pi/2): the forearm runs along its z axis -->
              <body name="wam_tool" pos="-0.02794 0 0" quat="0.70710678 -0.70710678 0 0">
                <geom name="wam_link4_forearm" type="capsule" fromto="0 0 0.06 0 0 0.27" size="0.035"/>
                <site name="wam_endpoint" pos="0 0 0.46196" size="0.008" group="4" rgba="0 1 0 1"/>
                <body name="talon_mount" pos="0 0 0.30">
                  <attach model="talon" body="base" prefix="talon_"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- joint torque = motor torque (1.5 N m peak, 2.1.1) x cable reduction (config.WamLimits);
         J2 is driven by two motors through the shoulder differential (2.1.1) -->
    <motor name="wam_m1" joint="wam_j1" ctrlrange="-45 45"/>
    <motor name="wam_m2" joint="wam_j2" ctrlrange="-90 90"/>
    <motor name="wam_m3" joint="wam_j3" ctrlrange="-37.5 37.5"/>
    <motor name="wam_m4" joint="wam_j4" ctrlrange="-30 30"/>
  </actuator>
</mujoco>
