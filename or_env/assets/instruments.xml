<!--
  The six instrument kinds on the Mayo tray, built from primitives at real size and mass.

  Every instrument body is named "instrument_<kind><index>" (replicated kinds get an index) and
  lies flat in its tray slot along +y, its handle towards +y. Each has
    - one collision box (class instrument_collision) bounding the instrument,
    - visual geoms (class instrument_visual) that neither collide nor weigh,
    - site "grip_*" on the top face where the electromagnet holds it; the site frame is the tool
      frame at grasp: z into the instrument (down), x along the handle,
    - site "handle_*" where the surgeon's palm closes on it (handover is handle first).
  Masses and lengths (typical catalogue values for stainless instruments):
    scalpel   No. 3 handle with No. 10 blade   16 cm   30 g
    forceps   Adson/DeBakey tissue forceps     15 cm   25 g
    retractor Army-Navy retractor              21 cm   90 g
    scissors  Metzenbaum scissors              18 cm   60 g
    hemostat  Kelly hemostatic forceps         14 cm   45 g
    needle    Mayo-Hegar needle holder loaded
              with a curved suture needle      16 cm   60 g
  Slots are 42 mm apart along the tray (x); the slot layout is the instruments' initial
  poses (the tray is in operating_room.xml).
-->
<mujoco model="instruments">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="instrument">
      <default class="instrument_collision">
        <geom type="box" contype="4" conaffinity="5" group="3" friction="0.6 0.01 0.001"
              solref="0.004 1" rgba="0.6 0.6 0.6 0.3"/>
      </default>
      <default class="instrument_visual">
        <geom contype="0" conaffinity="0" group="1" mass="0" rgba="0.78 0.8 0.83 1"/>
      </default>
      <site group="4" size="0.004" rgba="0 1 0 1"/>
    </default>
  </default>

  <worldbody>
    <body name="instrument_scalpel" pos="0.770 -0.12 1.123" childclass="instrument">
      <freejoint name="instrument_scalpel_free"/>
      <inertial pos="0 0.01 0" mass="0.030" diaginertia="6.4e-5 4e-7 6.4e-5"/>
      <geom name="instrument_scalpel_box" class="instrument_collision" size="0.007 0.08 0.003"/>
      <geom class="instrument_visual" type="box" size="0.006 0.06 0.0018" pos="0 0.02 0"/>
      <geom class="instrument_visual" type="box" size="0.0045 0.02 0.0005" pos="0 -0.058 0" rgba="0.9 0.92 0.95 1"/>
      <site name="grip_scalpel" pos="0 0.0 0.003" xyaxes="0 1 0 1 0 0"/>
      <site name="handle_scalpel" pos="0 0.06 0"/>
    </body>

    <replicate count="2" offset="0.042 0 0">
      <body name="instrument_forceps" pos="0.812 -0.12 1.123" childclass="instrument">
        <freejoint name="instrument_forceps_free"/>
        <inertial pos="0 0.01 0" mass="0.025" diaginertia="4.7e-5 5e-7 4.7e-5"/>
        <geom name="instrument_forceps_box" class="instrument_collision" size="0.008 0.075 0.003"/>
        <geom class="instrument_visual" type="box" size="0.0025 0.075 0.0015" pos="-0.004 0 0" euler="0 0 0.03"/>
        <geom class="instrument_visual" type="box" size="0.0025 0.075 0.0015" pos="0.004 0 0" euler="0 0 -0.03"/>
        <site name="grip_forceps" pos="0 -0.02 0.003" xyaxes="0 1 0 1 0 0"/>
        <site name="handle_forceps" pos="0 0.05 0"/>
      </body>
    </replicate>

    <body name="instrument_retractor" pos="0.896 -0.12 1.123" childclass="instrument">
      <freejoint name="instrument_retractor_free"/>
      <inertial pos="0 0 0" mass="0.090" diaginertia="3.3e-4 3e-6 3.3e-4"/>
      <geom name="instrument_retractor_box" class="instrument_collision" size="0.011 0.105 0.003"/>
      <geom class="instrument_visual" type="box" size="0.008 0.085 0.0015"/>
      <geom class="instrument_visual" type="box" size="0.011 0.01 0.0015" pos="0 0.095 0"/>
      <geom class="instrument_visual" type="box" size="0.009 0.01 0.0015" pos="0 -0.095 0"/>
      <site name="grip_retractor" pos="0 -0.03 0.003" xyaxes="0 1 0 1 0 0"/>
      <site name="handle_retractor" pos="0 0.06 0"/>
    </body>

    <body name="instrument_scissors" pos="0.938 -0.12 1.123" childclass="instrument">
      <freejoint name="instrument_scissors_free"/>
      <inertial pos="0 0.02 0" mass="0.060" diaginertia="1.6e-4 3e-6 1.6e-4"/>
      <geom name="instrument_scissors_box" class="instrument_collision" size="0.013 0.09 0.003"/>
      <geom class="instrument_visual" type="box" size="0.0035 0.045 0.0018" pos="0 -0.045 0" rgba="0.85 0.87 0.9 1"/>
      <geom class="instrument_visual" type="box" size="0.0025 0.03 0.0018" pos="-0.004 0.035 0"/>
      <geom class="instrument_visual" type="box" size="0.0025 0.03 0.0018" pos="0.004 0.035 0"/>
      <geom class="instrument_visual" type="cylinder" size="0.009 0.0018" pos="-0.006 0.076 0" rgba="0.85 0.7 0.2 1"/>
      <geom class="instrument_visual" type="cylinder" size="0.009 0.0018" pos="0.006 0.076 0" rgba="0.85 0.7 0.2 1"/>
      <site name="grip_scissors" pos="0 -0.02 0.003" xyaxes="0 1 0 1 0 0"/>
      <site name="handle_scissors" pos="0 0.07 0"/>
    </body>

    <replicate count="4" offset="0.042 0 0">
      <body name="instrument_hemostat" pos="0.980 -0.12 1.123" childclass="instrument">
        <freejoint name="instrument_hemostat_free"/>
        <inertial pos="0 0.015 0" mass="0.045" diaginertia="7.4e-5 2e-6 7.4e-5"/>
        <geom name="instrument_hemostat_box" class="instrument_collision" size="0.012 0.07 0.003"/>
        <geom class="instrument_visual" type="box" size="0.003 0.03 0.0018" pos="0 -0.04 0"/>
        <geom class="instrument_visual" type="box" size="0.0022 0.025 0.0018" pos="-0.004 0.02 0"/>
        <geom class="instrument_visual" type="box" size="0.0022 0.025 0.0018" pos="0.004 0.02 0"/>
        <geom class="instrument_visual" type="cylinder" size="0.0085 0.0018" pos="-0.006 0.058 0" rgba="0.3 0.35 0.8 1"/>
        <geom class="instrument_visual" type="cylinder" size="0.0085 0.0018" pos="0.006 0.058 0" rgba="0.3 0.35 0.8 1"/>
        <site name="grip_hemostat" pos="0 -0.02 0.003" xyaxes="0 1 0 1 0 0"/>
        <site name="handle_hemostat" pos="0 0.058 0"/>
      </body>
    </replicate>

    <replicate count="2" offset="0.042 0 0">
      <body name="instrument_needle" pos="1.148 -0.12 1.123" childclass="instrument">
        <freejoint name="instrument_needle_free"/>
        <inertial pos="0 0.015 0" mass="0.060" diaginertia="1.3e-4 3e-6 1.3e-4"/>
        <geom name="instrument_needle_box" class="instrument_collision" size="0.012 0.08 0.003"/>
        <geom class="instrument_visual" type="box" size="0.0035 0.03 0.0018" pos="0 -0.05 0"/>
        <geom class="instrument_visual" type="box" size="0.0025 0.03 0.0018" pos="-0.004 0.025 0"/>
        <geom class="instrument_visual" type="box" size="0.0025 0.03 0.0018" pos="0.004 0.025 0"/>
        <geom class="instrument_visual" type="cylinder" size="0.0085 0.0018" pos="-0.006 0.066 0" rgba="0.85 0.7 0.2 1"/>
        <geom class="instrument_visual" type="cylinder" size="0.0085 0.0018" pos="0.006 0.066 0" rgba="0.85 0.7 0.2 1"/>
        <geom class="instrument_visual" type="capsule" size="0.0007" fromto="-0.008 -0.08 0 0.008 -0.078 0" rgba="0.2 0.2 0.2 1"/>
        <site name="grip_needle" pos="0 -0.02 0.003" xyaxes="0 1 0 1 0 0"/>
        <site name="handle_needle" pos="0 0.066 0"/>
      </body>
    </replicate>
  </worldbody>
</mujoco>
