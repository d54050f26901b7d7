<!--
  The operating room of ornurse (metres, kilograms, seconds; z up).

  Layout, seen from above (x along the operating table, y across it):
    - operating table, top at 0.85 m, with a supine patient phantom (head at -x), abdomen draped;
    - the surgeon stands at the table's -y side facing +y, so the surgeon's right is +x;
    - the nurse robot (UR5e, ur5e.xml) on a pedestal at the surgeon's right, base at 0.80 m;
    - the Mayo stand with the instrument tray over the patient's legs, in the robot's reach (instruments.xml: 11 instruments
      of six kinds; the slots are the instruments' initial poses);
    - a spare tray beside the handover point, across the table from the surgeon (two spots where
      the nurse sets instruments down near the hand);
    - a basin for used instruments on a side table behind the surgeon's right;
    - a Kinect v2 on a stand across the table, facing the surgeon (its view is the "surgeon"
      camera).
  The surgeon is kinematic: head, right upper arm, forearm and hand are mocap bodies that
  or_env/surgeon_figure.py poses from the cue channels every frame; the fingers are hinged to the
  hand and driven by position actuators (open or closed as kinect.handRight_state says).

  Contact groups (contype / conaffinity):
    static room and patient 1 / 2, surgeon 8 / 2, robot 2 / 1, instruments 4 / 5.
  So the robot touches the room, the patient and the surgeon (reported as collisions, never
  wanted) but neither itself nor the instruments (the magnet holds them through a weld); the
  instruments rest on the tray and on each other but pass through the surgeon's glove, which
  holds them through a weld as well.

  Physics: 2 ms step, implicitfast integrator (stiff servo damping), elliptic friction cones.
-->
<mujoco model="operating_room">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic">
    <flag sleep="enable"/>
  </option>
  <size memory="8M"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="-135" elevation="-25"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.9 0.92" rgb2="0.55 0.62 0.66" width="256" height="256"/>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.62 0.68 0.66" rgb2="0.56 0.62 0.6" width="256" height="256"/>
    <material name="floor" texture="floor_tex" texrepeat="8 8"/>
    <material name="steel" rgba="0.72 0.74 0.77 1" specular="0.8" shininess="0.8"/>
    <material name="table_pad" rgba="0.15 0.15 0.18 1"/>
    <material name="drape" rgba="0.25 0.55 0.6 1"/>
    <material name="skin" rgba="0.86 0.68 0.56 1"/>
    <material name="gown" rgba="0.3 0.5 0.62 1"/>
    <material name="glove" rgba="0.55 0.7 0.85 1"/>
    <material name="cap" rgba="0.35 0.6 0.75 1"/>
    <material name="mask" rgba="0.75 0.85 0.9 1"/>
    <material name="dark" rgba="0.12 0.12 0.14 1"/>
  </asset>

  <default>
    <default class="room">
      <geom contype="1" conaffinity="2" group="0"/>
    </default>
    <default class="surgeon">
      <geom contype="8" conaffinity="2" group="0" material="gown" mass="0"/>
      <default class="glove">
        <geom material="glove"/>
      </default>
      <default class="finger">
        <joint type="hinge" axis="0 -1 0" range="0 1.5" armature="0.002" damping="0.02"/>
        <geom material="glove" contype="0" conaffinity="0" mass="0.02"/>
      </default>
    </default>
  </default>

  <include file="ur5e.xml"/>
  <include file="instruments.xml"/>

  <worldbody>
    <light name="ceiling" pos="0.3 -0.4 3.0" dir="0 0 -1" directional="false" diffuse="0.55 0.55 0.55" castshadow="true"/>
    <light name="or_lamp" pos="-0.2 0.4 2.3" dir="0.1 -0.2 -1" diffuse="0.45 0.45 0.42" castshadow="false"/>
    <geom name="floor" class="room" type="plane" size="4 4 0.05" material="floor"/>

    <body name="look_target" pos="0.55 -0.3 1.1"/>
    <camera name="overview" mode="targetbody" target="look_target" pos="1.85 1.25 2.0" fovy="45"/>
    <camera name="nurse" pos="1.45 -1.25 1.85" xyaxes="0.8042 0.5944 0 -0.2613 0.3536 0.8982" fovy="55"/>

    <!-- operating table and patient phantom -->
    <body name="table">
      <geom name="table_top" class="room" type="box" size="1.0 0.28 0.05" pos="0 0 0.80" material="table_pad"/>
      <geom name="table_column" class="room" type="box" size="0.15 0.12 0.375" pos="0 0 0.375" material="steel"/>
      <geom name="table_foot" class="room" type="box" size="0.45 0.25 0.03" pos="0 0 0.03" material="steel"/>
    </body>
    <body name="patient">
      <geom name="patient_torso" class="room" type="box" size="0.42 0.17 0.09" pos="-0.28 0 0.94" material="drape"/>
      <geom name="patient_abdomen" class="room" type="ellipsoid" size="0.2 0.15 0.06" pos="0.1 0 0.99" material="drape"/>
      <geom name="patient_incision" type="box" size="0.07 0.06 0.002" pos="0.12 0 1.05" contype="0" conaffinity="0" material="skin"/>
      <geom name="patient_head" class="room" type="sphere" size="0.1" pos="-0.82 0 0.95" material="skin"/>
      <geom name="patient_leg_r" class="room" type="capsule" size="0.07" fromto="0.16 -0.09 0.93 0.92 -0.09 0.92" material="drape"/>
      <geom name="patient_leg_l" class="room" type="capsule" size="0.07" fromto="0.16 0.09 0.93 0.92 0.09 0.92" material="drape"/>
      <geom name="anaesthesia_screen" class="room" type="box" size="0.02 0.35 0.25" pos="-0.62 0 1.25" material="drape"/>
    </body>

    <!-- nurse pedestal, Mayo stand with tray, used-instrument basin, Kinect -->
    <body name="pedestal">
      <geom name="pedestal_column" class="room" type="box" size="0.12 0.12 0.475" pos="0.70 -0.45 0.475" material="dark"/>
    </body>
    <body name="mayo_stand" pos="0.98 -0.12 1.115">
      <geom name="tray" class="room" type="box" size="0.26 0.16 0.005" material="steel"/>
      <geom name="tray_rim_px" class="room" type="box" size="0.004 0.16 0.012" pos="0.264 0 0.008" material="steel"/>
      <geom name="tray_rim_nx" class="room" type="box" size="0.004 0.16 0.012" pos="-0.264 0 0.008" material="steel"/>
      <geom name="tray_rim_py" class="room" type="box" size="0.264 0.004 0.012" pos="0 0.164 0.008" material="steel"/>
      <geom name="tray_rim_ny" class="room" type="box" size="0.264 0.004 0.012" pos="0 -0.164 0.008" material="steel"/>
      <geom name="mayo_arm" class="room" type="box" size="0.015 0.15 0.01" pos="0.2 0.31 -0.015" material="steel"/>
      <geom name="mayo_post" class="room" type="cylinder" size="0.018 0.55" pos="0.2 0.46 -0.565" material="steel"/>
      <geom name="mayo_base" class="room" type="cylinder" size="0.2 0.015" pos="0.2 0.46 -1.1" material="steel"/>
    </body>
    <!-- spare tray beside the handover point, across the table from the surgeon: instruments the
         nurse sets down near the hand (the runner-up guess, a swapped-out one) instead of in
         their Mayo slots; sites spare_* are instrument body origins at rest, lying along +y -->
    <body name="side_tray" pos="0.74 0.22 1.115">
      <geom name="tray_side" class="room" type="box" size="0.07 0.14 0.005" material="steel"/>
      <geom name="tray_side_rim_px" class="room" type="box" size="0.004 0.14 0.012" pos="0.074 0 0.008" material="steel"/>
      <geom name="tray_side_rim_nx" class="room" type="box" size="0.004 0.14 0.012" pos="-0.074 0 0.008" material="steel"/>
      <geom name="tray_side_rim_py" class="room" type="box" size="0.074 0.004 0.012" pos="0 0.144 0.008" material="steel"/>
      <geom name="tray_side_rim_ny" class="room" type="box" size="0.074 0.004 0.012" pos="0 -0.144 0.008" material="steel"/>
      <geom name="tray_side_arm" class="room" type="box" size="0.015 0.04 0.01" pos="0 0.18 -0.015" material="steel"/>
      <geom name="tray_side_post" class="room" type="cylinder" size="0.018 0.55" pos="0 0.22 -0.565" material="steel"/>
      <geom name="tray_side_base" class="room" type="cylinder" size="0.15 0.015" pos="0 0.22 -1.1" material="steel"/>
      <site name="spare_0" pos="-0.03 0 0.008" size="0.01" group="4"/>
      <site name="spare_1" pos="0.03 0 0.008" size="0.01" group="4"/>
    </body>
    <body name="used_basin" pos="0.40 -0.85 0.82">
      <geom name="basin_table" class="room" type="box" size="0.18 0.14 0.01" material="steel"/>
      <geom name="basin_leg" class="room" type="cylinder" size="0.02 0.405" pos="0 0 -0.415" material="steel"/>
      <geom name="basin_floor" class="room" type="box" size="0.13 0.09 0.004" pos="0 0 0.014" rgba="0.8 0.8 0.85 1"/>
      <geom name="basin_wall_px" class="room" type="box" size="0.004 0.09 0.025" pos="0.134 0 0.035" rgba="0.8 0.8 0.85 1"/>
      <geom name="basin_wall_nx" class="room" type="box" size="0.004 0.09 0.025" pos="-0.134 0 0.035" rgba="0.8 0.8 0.85 1"/>
      <geom name="basin_wall_py" class="room" type="box" size="0.134 0.004 0.025" pos="0 0.094 0.035" rgba="0.8 0.8 0.85 1"/>
      <geom name="basin_wall_ny" class="room" type="box" size="0.134 0.004 0.025" pos="0 -0.094 0.035" rgba="0.8 0.8 0.85 1"/>
      <site name="basin_drop" pos="0 0 0.03" size="0.01" group="4"/>
    </body>
    <body name="kinect" pos="0 1.3 1.7">
      <geom name="kinect_body" class="room" type="box" size="0.125 0.035 0.03" material="dark"/>
      <geom name="kinect_stand" class="room" type="cylinder" size="0.015 0.835" pos="0 0 -0.865" material="steel"/>
      <camera name="surgeon" pos="0 -0.04 0" xyaxes="-0.9932 -0.1168 0 0.0266 -0.2260 0.9738" fovy="55"/>
    </body>

    <!-- the surgeon: a static body and mocap head and right arm -->
    <body name="surgeon" pos="0 -0.43 0" childclass="surgeon">
      <geom name="surgeon_leg_r" type="capsule" size="0.065" fromto="0.1 0 0.05 0.1 0 0.88"/>
      <geom name="surgeon_leg_l" type="capsule" size="0.065" fromto="-0.1 0 0.05 -0.1 0 0.88"/>
      <geom name="surgeon_torso" type="box" size="0.18 0.11 0.3" pos="0 0 1.15"/>
      <geom name="surgeon_neck" type="capsule" size="0.045" fromto="0 0 1.44 0 0.01 1.53" material="skin"/>
      <geom name="surgeon_shoulder_r" type="sphere" size="0.06" pos="0.2 0 1.4"/>
      <geom name="surgeon_shoulder_l" type="sphere" size="0.06" pos="-0.2 0 1.4"/>
      <geom name="surgeon_upperarm_l" type="capsule" size="0.045" fromto="-0.2 0 1.4 -0.25 0.08 1.13"/>
      <geom name="surgeon_forearm_l" class="glove" type="capsule" size="0.037" fromto="-0.25 0.08 1.13 -0.12 0.33 1.1"/>
      <geom name="surgeon_hand_l" class="glove" type="box" size="0.045 0.035 0.015" pos="-0.1 0.38 1.09"/>
    </body>
    <body name="surgeon_head" mocap="true" pos="0 -0.41 1.62" childclass="surgeon">
      <geom name="surgeon_head_geom" type="sphere" size="0.095" material="skin"/>
      <geom name="surgeon_cap" type="ellipsoid" size="0.1 0.1 0.06" pos="0 -0.01 0.05" material="cap"/>
      <geom name="surgeon_mask" type="box" size="0.07 0.01 0.04" pos="0 0.09 -0.03" material="mask"/>
      <geom name="surgeon_visor" type="box" size="0.07 0.005 0.015" pos="0 0.095 0.025" rgba="0.6 0.8 0.9 0.5"/>
    </body>
    <body name="surgeon_upperarm" mocap="true" pos="0.2 -0.43 1.4" quat="0.7729 -0.2144 0.4941 0.3354" childclass="surgeon">
      <geom name="surgeon_upperarm_geom" type="capsule" size="0.045" fromto="0 0 0 0.3 0 0"/>
    </body>
    <body name="surgeon_forearm" mocap="true" pos="0.286 -0.338 1.1277" quat="0.568 0.1092 -0.0764 0.8122" childclass="surgeon">
      <geom name="surgeon_forearm_geom" class="glove" type="capsule" size="0.036" fromto="0 0 0 0.26 0 0"/>
    </body>
    <body name="surgeon_hand" mocap="true" pos="0.2 -0.1025 1.1964" quat="0.568 0.1092 -0.0764 0.8122" childclass="surgeon">
      <geom name="surgeon_palm" class="glove" type="box" size="0.045 0.04 0.014" pos="0.045 0 0"/>
      <site name="surgeon_palm" pos="0.05 0 0.02" size="0.008" group="4"/>
      <body name="surgeon_fingers" pos="0.09 0 0.005" gravcomp="1">
        <joint name="surgeon_fingers" class="finger"/>
        <geom name="surgeon_fingers_geom" class="finger" type="box" size="0.04 0.038 0.009" pos="0.04 0 0"/>
      </body>
      <body name="surgeon_thumb" pos="0.03 0.045 0.005" euler="0 0 0.8" gravcomp="1">
        <joint name="surgeon_thumb" class="finger"/>
        <geom name="surgeon_thumb_geom" class="finger" type="capsule" size="0.011" fromto="0 0 0 0.055 0 0"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="surgeon_fingers" joint="surgeon_fingers" kp="2" ctrlrange="0 1.5"/>
    <position name="surgeon_thumb" joint="surgeon_thumb" kp="2" ctrlrange="0 1.5"/>
  </actuator>

</mujoco>
