<!-- NBA court: 28.65 x 15.24 m hardwood floor centred near the origin (dataset coordinates are SportVU feet
     x 0.3048 minus (14, 7) m, so the court spans x -14..14.65, y -7..8.24).
     The viewer camera is the authors' Unity camera (0, 11, -12) y-up, pitched 45 degrees down, fovy 60,
     expressed in MuJoCo's z-up frame (see README.md in this folder). Players and labels are added by
     rllabel.scene.build for the number of objects a batch needs. -->
<mujoco model="rllabel_court">
  <include file="common/visual.xml"/>
  <option timestep="0.02" gravity="0 0 0" integrator="Euler">
    <!-- Nothing collides and the label square is enforced by rllabel.scene.sim: skip both phases. -->
    <flag contact="disable" constraint="disable"/>
  </option>
  <asset>
    <texture name="court_tex" type="2d" builtin="checker" rgb1="0.80 0.62 0.40" rgb2="0.76 0.58 0.37" width="512" height="512"/>
    <material name="court" texture="court_tex" texrepeat="14 8"/>
    <material name="court_line" rgba="1 1 1 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" pos="0.33 0.62 0" size="16 9 0.1" material="court" contype="0" conaffinity="0"/>
    <geom name="centre_line" type="box" pos="0.33 0.62 0.001" size="0.03 7.62 0.001" material="court_line" contype="0" conaffinity="0"/>
    <geom name="centre_circle" type="cylinder" pos="0.33 0.62 0.0005" size="1.83 0.0005" rgba="0.70 0.50 0.30 1" contype="0" conaffinity="0"/>
    <!-- Court markings (visual only, no contacts): sidelines and baselines of the 28.65 x 15.24 m court, and the
         two keys (4.88 m wide, 5.79 m deep from each baseline). -->
    <geom name="sideline_near" type="box" pos="0.33 -7.0 0.001" size="14.325 0.03 0.001" material="court_line" contype="0" conaffinity="0"/>
    <geom name="sideline_far" type="box" pos="0.33 8.24 0.001" size="14.325 0.03 0.001" material="court_line" contype="0" conaffinity="0"/>
    <geom name="baseline_left" type="box" pos="-14.0 0.62 0.001" size="0.03 7.62 0.001" material="court_line" contype="0" conaffinity="0"/>
    <geom name="baseline_right" type="box" pos="14.65 0.62 0.001" size="0.03 7.62 0.001" material="court_line" contype="0" conaffinity="0"/>
    <geom name="key_left" type="box" pos="-11.105 0.62 0.0004" size="2.895 2.44 0.0004" rgba="0.70 0.50 0.30 1" contype="0" conaffinity="0"/>
    <geom name="key_right" type="box" pos="11.755 0.62 0.0004" size="2.895 2.44 0.0004" rgba="0.70 0.50 0.30 1" contype="0" conaffinity="0"/>
    <camera name="viewer" pos="0 -12 11" xyaxes="1 0 0 0 0.70710678 0.70710678" fovy="60"/>
  </worldbody>
</mujoco>
