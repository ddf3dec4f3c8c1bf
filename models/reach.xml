<!-- Planar 2-link reaching arm driven by position servos (for DMP tracking and reaching).
     Horizontal plane (hinges about z, no gravity effect); links 0.3 m and 0.25 m.
     Servos: kp = 20 N*m/rad, ctrl = target joint angle (rad), ctrlrange = joint range.
     Sites: "fingertip" at the end of link 2, "target" in the world (move it with
     Model::set_site_pos). Timestep 0.002 s; a control step of 5 substeps is 0.01 s. -->
<mujoco model="reach">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true" damping="0.5" armature="0.01"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.02"/>
    <position ctrllimited="true" kp="20"/>
  </default>
  <worldbody>
    <camera name="top" pos="0 0 2" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="ground" type="plane" pos="0 0 -0.05" size="1 1 0.1" rgba="0.9 0.9 0.9 1"/>
    <site name="target" pos="0.3 0.25 0" size="0.02" rgba="0.9 0.2 0.2 1"/>
    <body name="upper" pos="0 0 0">
      <joint name="shoulder" range="-2.6 2.6"/>
      <geom name="upper" fromto="0 0 0 0.3 0 0" mass="0.5"/>
      <body name="lower" pos="0.3 0 0">
        <joint name="elbow" range="-2.6 2.6"/>
        <geom name="lower" fromto="0 0 0 0.25 0 0" mass="0.3"/>
        <site name="fingertip" pos="0.25 0 0" size="0.015"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="shoulder" joint="shoulder" ctrlrange="-2.6 2.6"/>
    <position name="elbow" joint="elbow" ctrlrange="-2.6 2.6"/>
  </actuator>
  <sensor>
    <framepos name="fingertip" objtype="site" objname="fingertip"/>
  </sensor>
</mujoco>
