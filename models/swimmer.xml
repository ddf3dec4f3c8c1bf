<!-- Swimmer (NIPS 2014 GPS's swimming task; our own design): three capsule links of 0.3 m in
     the x-y plane, in a viscous, dense medium (MuJoCo's inertia-box fluid model: drag
     across a link is much larger than along it, which is what makes undulation swim).
     Planar root: slides along x and y and a hinge about z, then two body hinges ("j1", "j2",
     +-1.6 rad) driven by torque motors (+-1 N*m). qpos = (x, y, heading, j1, j2): nq = nv = 5,
     a 10-dimensional state, 2 actions. Site "nose" at the head's tip. No gravity, no contacts.
     Site "target" 0.5 m ahead of the nose. RK4 at 0.01 s; control period 5 substeps. Every range states `limited` (MuJoCo 2.2.2). -->
<mujoco model="swimmer">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 0" density="4000" viscosity="0.1"/>
  <default>
    <joint limited="false" damping="0.05" armature="0.01"/>
    <geom type="capsule" size="0.025" density="1000" contype="0" conaffinity="0" rgba="0.8 0.5 0.2 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <camera name="top" pos="0.4 0 2.2" xyaxes="1 0 0 0 1 0" fovy="60"/>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.1" size="3 3 0.1" rgba="0.5 0.6 0.7 1"/>
    <site name="target" pos="0.8 0 0" size="0.04" rgba="0.2 0.8 0.2 1"/>
    <body name="head" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" damping="0"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0"/>
      <joint name="heading" type="hinge" axis="0 0 1" damping="0"/>
      <geom name="head" fromto="0.3 0 0 0 0 0" rgba="0.9 0.4 0.2 1"/>
      <site name="nose" pos="0.3 0 0" size="0.02"/>
      <body name="mid" pos="0 0 0">
        <joint name="j1" type="hinge" axis="0 0 1" limited="true" range="-1.6 1.6"/>
        <geom name="mid" fromto="0 0 0 -0.3 0 0"/>
        <body name="tail" pos="-0.3 0 0">
          <joint name="j2" type="hinge" axis="0 0 1" limited="true" range="-1.6 1.6"/>
          <geom name="tail" fromto="0 0 0 -0.3 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="j1" joint="j1"/>
    <motor name="j2" joint="j2"/>
  </actuator>
</mujoco>
