<!--
  The scrub-nurse arm: a Universal Robots UR5e built from primitives and its DH parameters.

  Kinematics (Universal Robots, "DH parameters for calculations of forward and inverse kinematics",
  UR e-Series; the same numbers as the UR5e data sheet's working radius of 850 mm):
    joint  d [m]     a [m]     alpha [rad]
    1      0.1625    0         pi/2
    2      0         -0.425    0
    3      0         -0.3922   0
    4      0.1333    0         pi/2
    5      0.0997    0         -pi/2
    6      0.0996    0         0
  Each link body is the DH frame i-1 turned by the joint angle about its z axis; the child body
  sits at (a_i, 0, d_i) turned by alpha_i about x. Joint zero is UR's zero (arm stretched
  horizontally).
  Joint ranges: UR5e data sheet, +-360 deg for every joint; the elbow is restricted to +-180 deg
  because the forearm hits the upper arm beyond that (as in UR's own robot description).
  Link masses: UR5e dynamics parameters (3.761, 8.058, 2.846, 1.37, 1.3, 0.365 kg).
  Torque limits: 150 N m (base, shoulder, elbow), 28 N m (wrists), UR5e data sheet joint sizes.
  Speed limits (180 deg/s per joint) and the acceleration/jerk used for planning live in
  controllers/trajectory.py (ArmLimits), which MuJoCo cannot enforce.

  Actuation: per joint a position servo (kp) plus a velocity servo (kv) whose set-point is the
  planned joint velocity, so the pair is a PD controller with velocity feed-forward; gravity is
  compensated with the bodies' gravcomp attribute (qfrc_gravcomp, applied as a passive force).

  Gripper: an electromagnet (as the Penelope scrub-nurse robot used) at the flange. Grasping is a
  weld equality constraint between the magnet and one instrument, switched on when the tool face
  is at the instrument; or_env/scene.py adds one (inactive) weld per instrument.

  This file is a complete model (the IK solver loads it alone) and is included by
  operating_room.xml; the base (0.70, -0.45, 0.95) sits on the nurse pedestal of that room.
-->
<mujoco model="ur5e">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="ur5e">
      <joint axis="0 0 1" armature="0.1" damping="1" frictionloss="0"/>
      <geom contype="2" conaffinity="1" group="2" rgba="0.7 0.72 0.75 1" mass="0"/>
      <default class="ur5e_housing">
        <geom type="cylinder" rgba="0.2 0.45 0.75 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="ur5e_base" pos="0.70 -0.45 0.95" childclass="ur5e">
      <geom name="ur5e_base_geom" type="cylinder" size="0.075 0.04" pos="0 0 0.04" rgba="0.25 0.25 0.28 1"/>
      <body name="ur5e_link1" gravcomp="1">
        <joint name="shoulder_pan" range="-6.2832 6.2832"/>
        <inertial pos="0 0 0.09" mass="3.761" diaginertia="0.0102 0.0102 0.0067"/>
        <geom name="ur5e_link1_geom" type="capsule" fromto="0 0 0.075 0 0 0.1625" size="0.06"/>
        <body name="ur5e_link2" pos="0 0 0.1625" quat="0.7071068 0.7071068 0 0" gravcomp="1">
          <joint name="shoulder_lift" range="-6.2832 6.2832"/>
          <inertial pos="-0.2125 0 0.138" mass="8.058" diaginertia="0.0151 0.1339 0.1339"/>
          <geom name="ur5e_shoulder_housing" class="ur5e_housing" size="0.062 0.075" pos="0 0 0.07"/>
          <geom name="ur5e_link2_geom" type="capsule" fromto="-0.02 0 0.138 -0.405 0 0.138" size="0.055"/>
          <geom name="ur5e_elbow_housing" class="ur5e_housing" size="0.055 0.07" pos="-0.425 0 0.07"/>
          <body name="ur5e_link3" pos="-0.425 0 0" gravcomp="1">
            <joint name="elbow" range="-3.1416 3.1416"/>
            <inertial pos="-0.196 0 0.007" mass="2.846" diaginertia="0.0041 0.0394 0.0394"/>
            <geom name="ur5e_link3_geom" type="capsule" fromto="-0.02 0 0.007 -0.372 0 0.007" size="0.042"/>
            <body name="ur5e_link4" pos="-0.3922 0 0" gravcomp="1">
              <joint name="wrist_1" range="-6.2832 6.2832"/>
              <inertial pos="0 0 0.127" mass="1.37" diaginertia="0.0021 0.0021 0.0021"/>
              <geom name="ur5e_wrist1_housing" class="ur5e_housing" size="0.042 0.06" pos="0 0 0.09"/>
              <body name="ur5e_link5" pos="0 0 0.1333" quat="0.7071068 0.7071068 0 0" gravcomp="1">
                <joint name="wrist_2" range="-6.2832 6.2832"/>
                <inertial pos="0 0 0.0997" mass="1.3" diaginertia="0.002 0.002 0.002"/>
                <geom name="ur5e_wrist2_housing" class="ur5e_housing" size="0.042 0.055" pos="0 0 0.0997"/>
                <body name="ur5e_link6" pos="0 0 0.0997" quat="0.7071068 -0.7071068 0 0" gravcomp="1">
                  <joint name="wrist_3" range="-6.2832 6.2832"/>
                  <inertial pos="0 0 0.08" mass="0.365" diaginertia="0.0003 0.0003 0.0003"/>
                  <geom name="ur5e_wrist3_housing" class="ur5e_housing" size="0.04 0.022" pos="0 0 0.077"/>
                  <body name="magnet" pos="0 0 0.0996" gravcomp="1">
                    <inertial pos="0 0 0.03" mass="0.4" diaginertia="0.0002 0.0002 0.0001"/>
                    <geom name="magnet_housing" type="cylinder" size="0.032 0.025" pos="0 0 0.025" rgba="0.3 0.3 0.32 1"/>
                    <geom name="magnet_face" type="cylinder" size="0.026 0.004" pos="0 0 0.054" rgba="0.75 0.2 0.15 1"/>
                    <site name="tcp" pos="0 0 0.058" size="0.006" rgba="1 0 0 1" group="3"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- (MJCF defaults share one actuator slot per class, so the servos are spelled out) -->
    <position name="shoulder_pan_pos" joint="shoulder_pan" kp="2000" forcerange="-150 150" ctrlrange="-6.2832 6.2832"/>
    <position name="shoulder_lift_pos" joint="shoulder_lift" kp="2000" forcerange="-150 150" ctrlrange="-6.2832 6.2832"/>
    <position name="elbow_pos" joint="elbow" kp="2000" forcerange="-150 150" ctrlrange="-3.1416 3.1416"/>
    <position name="wrist_1_pos" joint="wrist_1" kp="500" forcerange="-28 28" ctrlrange="-6.2832 6.2832"/>
    <position name="wrist_2_pos" joint="wrist_2" kp="500" forcerange="-28 28" ctrlrange="-6.2832 6.2832"/>
    <position name="wrist_3_pos" joint="wrist_3" kp="500" forcerange="-28 28" ctrlrange="-6.2832 6.2832"/>
    <velocity name="shoulder_pan_vel" joint="shoulder_pan" kv="300" forcerange="-150 150" ctrlrange="-3.1416 3.1416"/>
    <velocity name="shoulder_lift_vel" joint="shoulder_lift" kv="300" forcerange="-150 150" ctrlrange="-3.1416 3.1416"/>
    <velocity name="elbow_vel" joint="elbow" kv="300" forcerange="-150 150" ctrlrange="-3.1416 3.1416"/>
    <velocity name="wrist_1_vel" joint="wrist_1" kv="40" forcerange="-28 28" ctrlrange="-3.1416 3.1416"/>
    <velocity name="wrist_2_vel" joint="wrist_2" kv="40" forcerange="-28 28" ctrlrange="-3.1416 3.1416"/>
    <velocity name="wrist_3_vel" joint="wrist_3" kv="40" forcerange="-28 28" ctrlrange="-3.1416 3.1416"/>
  </actuator>
</mujoco>
