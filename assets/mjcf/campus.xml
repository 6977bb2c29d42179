<!-- University campus (UCY students): a paved square of about 27 x 14.4 m (the RL-Label pixel scale of the
     720 x 576 video), centred on the origin. Same viewer camera as the court. -->
<mujoco model="rllabel_campus">
  <include file="common/visual.xml"/>
  <option timestep="0.02" gravity="0 0 0" integrator="Euler">
    <!-- Nothing collides and the label square is enforced by rllabel.scene.sim: skip both phases. -->
    <flag contact="disable" constraint="disable"/>
  </option>
  <asset>
    <texture name="paving_tex" type="2d" builtin="checker" rgb1="0.62 0.62 0.60" rgb2="0.56 0.56 0.54" width="512" height="512"/>
    <material name="paving" texture="paving_tex" texrepeat="20 10"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="16 9 0.1" material="paving" contype="0" conaffinity="0"/>
    <camera name="viewer" pos="0 -12 11" xyaxes="1 0 0 0 0.70710678 0.70710678" fovy="60"/>
  </worldbody>
</mujoco>
