<!-- Torque-limited pendulum for swing-up.
     Hinge about y at the origin; theta = 0 hangs straight down, theta = pi is upright.
     Point-like bob of 1 kg at l = 0.5 m, so m*g*l = 4.905 N*m; the motor is limited to 2 N*m,
     well below that: a swing-up must pump energy. Control period: 1 step of 0.01 s. -->
<mujoco model="pendulum">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81"/>
  <default>
    <joint limited="false" damping="0.05" armature="0"/>
    <geom contype="0" conaffinity="0"/>
    <motor ctrllimited="true"/>
  </default>
  <worldbody>
    <camera name="side" pos="0 -2.2 0" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <body name="pole" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0" pos="0 0 0"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.01" mass="0.001"/>
      <geom name="bob" type="sphere" pos="0 0 -0.5" size="0.05" mass="1"/>
      <site name="tip" pos="0 0 -0.5" size="0.01"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="1" ctrlrange="-2 2"/>
  </actuator>
  <sensor>
    <jointpos name="angle" joint="hinge"/>
    <jointvel name="angular_velocity" joint="hinge"/>
  </sensor>
</mujoco>
