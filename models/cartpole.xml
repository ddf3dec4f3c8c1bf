<!-- Cart-pole for swing-up and balancing.
     Cart on a rail along x (|x| <= 2 m, 1 kg); pole on a hinge about y (0.1 kg point-like tip mass
     at 1 m plus a light rod); theta = 0 hangs down, theta = pi is upright.
     A motor pushes the cart with up to 10 N (ctrl in [-1, 1], gear 10). Control step: 0.01 s. -->
<mujoco model="cartpole">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0.01" armature="0"/>
    <geom contype="0" conaffinity="0"/>
    <motor ctrllimited="true"/>
  </default>
  <worldbody>
    <camera name="side" pos="0 -6 0" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <light pos="0 -4 3" dir="0 1 -0.7"/>
    <geom name="rail" type="capsule" fromto="-2.2 0 0 2.2 0 0" size="0.01" rgba="0.5 0.5 0.5 1"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" limited="true" range="-2 2" damping="0.1"/>
      <geom name="cart" type="box" size="0.15 0.1 0.05" mass="1"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" limited="false"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0 -1" size="0.01" mass="0.01"/>
        <geom name="tip" type="sphere" pos="0 0 -1" size="0.04" mass="0.1"/>
        <site name="tip" pos="0 0 -1" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" gear="10" ctrlrange="-1 1"/>
  </actuator>
  <sensor>
    <jointpos name="cart_position" joint="slider"/>
    <jointpos name="pole_angle" joint="hinge"/>
    <jointvel name="cart_velocity" joint="slider"/>
    <jointvel name="pole_angular_velocity" joint="hinge"/>
  </sensor>
</mujoco>
