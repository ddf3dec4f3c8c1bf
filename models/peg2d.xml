<!-- 2D peg insertion (NIPS 2014 GPS flavour; our own design, the original model is not public).
     A planar 3-link arm in the x-z plane (hinges about y; positive angles turn a link downward):
     links of 0.5 m and 0.5 m, and the peg as the distal 0.5 m link (capsule, radius 0.02 m).
     qpos = 0 stretches the arm horizontally along +x.
     The slot: two static boxes whose inner faces are 0.05 m apart (5 mm clearance per side, as the 3D hole),
     centred at x = 0.6, from the opening at z = -0.6 down to the floor at z = -0.7. Move the slot
     per condition by editing the "slot" body's position (Model::set_body_pos).
     Sites: "peg_bottom" (distal tip), "peg_top"; "slot_floor" at the bottom centre of the slot.
     Gravity off, torque motors (+-10 N*m), Euler, 0.01 s timestep; control period 5 substeps.
     Only the peg collides, and only with the slot. -->
<mujoco model="peg2d">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 0" iterations="30"/>
  <size nconmax="50" njmax="200"/>
  <default>
    <joint type="hinge" axis="0 1 0" limited="true" damping="1" armature="0.04"/>
    <geom contype="0" conaffinity="0" friction="0.5 0.1 0.1" condim="3" margin="0.002"/>
    <motor ctrllimited="true" ctrlrange="-10 10"/>
  </default>
  <worldbody>
    <camera name="side" pos="0.4 -4 -0.2" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <light pos="0.5 -2 1" dir="0 1 -0.5"/>
    <body name="slot" pos="0.6 0 -0.6">
      <geom name="slot_left" type="box" pos="-0.125 0 -0.05" size="0.1 0.1 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <geom name="slot_right" type="box" pos="0.125 0 -0.05" size="0.1 0.1 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <geom name="slot_floor" type="box" pos="0 0 -0.125" size="0.3 0.1 0.025" contype="1" conaffinity="1" rgba="0.3 0.3 0.6 1"/>
      <site name="slot_floor" pos="0 0 -0.1" size="0.01"/>
      <site name="slot_opening" pos="0 0 0" size="0.01"/>
    </body>
    <body name="link1" pos="0 0 0">
      <joint name="j1" range="-2.5 2.5"/>
      <geom name="link1" type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" density="500"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="j2" range="-2.8 2.8"/>
        <geom name="link2" type="capsule" fromto="0 0 0 0.5 0 0" size="0.025" density="500"/>
        <body name="peg" pos="0.5 0 0">
          <joint name="j3" range="-2.8 2.8"/>
          <geom name="peg" type="capsule" fromto="0 0 0 0.48 0 0" size="0.02" density="1000" contype="2" conaffinity="1" rgba="0.8 0.5 0.2 1"/>
          <site name="peg_top" pos="0 0 0" size="0.01"/>
          <site name="peg_bottom" pos="0.5 0 0" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="j1" joint="j1"/>
    <motor name="j2" joint="j2"/>
    <motor name="j3" joint="j3"/>
  </actuator>
</mujoco>
