<!-- Shared visual settings and materials for every rllabel scene (included by court.xml and campus.xml).
     Shadows and reflections are off: offscreen rendering on the CPU (EGL/Mesa) is several times faster without
     them, and the label-placement metrics never depend on lighting. -->
<mujoco>
  <visual>
    <global offwidth="1920" offheight="1080" fovy="60"/>
    <quality shadowsize="0" offsamples="4"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <map znear="0.01" zfar="200"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>
  <asset>
    <material name="label_panel" rgba="0.97 0.97 0.92 0.95"/>
    <material name="leader" rgba="0.15 0.15 0.15 1"/>
    <material name="ray_collider" rgba="1 0 1 0.3"/>
    <material name="team_home" rgba="0.10 0.35 0.80 1"/>
    <material name="team_away" rgba="0.75 0.12 0.15 1"/>
    <material name="team_none" rgba="0.30 0.60 0.30 1"/>
  </asset>
</mujoco>
