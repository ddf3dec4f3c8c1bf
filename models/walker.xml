<!-- Walker (NIPS 2014 GPS's walking task; our own design): a planar biped of 7 links in the x-z
     plane: a torso (0.4 m), and per leg a thigh (0.45 m), a shin (0.45 m) and a foot
     (0.2 m). Planar root: slides along x ("rootx") and z ("rootz") and a hinge about y
     ("rooty", pitch), then hips, knees and ankles of both legs (hinges about y, each with its
     explicit range and limited="true"): nq = nv = 9, an 18-dimensional state, 6 torque motors
     (+-1 of gear 100, 80, 40 N*m at hip, knee, ankle). qpos = 0 stands upright: the torso's
     centre at z = 1.25 m, the feet flat on the floor at z = 0. Sites: "torso" (its centre),
     "left_foot", "right_foot". Gravity on, Euler at 0.005 s; control period 4 substeps.
     Body joints: damping 3 N*m*s/rad and armature 0.5 kg*m^2 (a geared motor's reflected
     rotor inertia). With 0.5 and 0.01 the light feet and shins answered a 1 N*m push within
     a few steps and no linear feedback along the plan kept the walker standing under
     exploration noise of sigma 0.01 (docs/control.md, the walker). -->
<mujoco model="walker">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.005" integrator="Euler" iterations="20"/>
  <size nconmax="50" njmax="200"/>
  <default>
    <joint type="hinge" axis="0 -1 0" limited="true" damping="3" armature="0.5"/>
    <geom type="capsule" contype="1" conaffinity="0" friction="0.9 0.1 0.1" condim="3" density="1000" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <camera name="side" mode="trackcom" pos="0 -4 1.0" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <light pos="0 -2 4" dir="0 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="50 2 0.1" contype="0" conaffinity="1" rgba="0.5 0.6 0.5 1"/>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" damping="0" armature="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" damping="0" armature="0"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" limited="false" damping="0" armature="0"/>
      <geom name="torso" fromto="0 0 -0.2 0 0 0.2" size="0.05"/>
      <site name="torso" pos="0 0 0" size="0.02"/>
      <body name="right_thigh" pos="0 0 -0.2">
        <joint name="right_hip" range="-2.6 0.5"/>
        <geom name="right_thigh" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="right_shin" pos="0 0 -0.45">
          <joint name="right_knee" range="-2.6 0"/>
          <geom name="right_shin" fromto="0 0 0 0 0 -0.45" size="0.04"/>
          <body name="right_foot" pos="0 0 -0.45">
            <joint name="right_ankle" range="-0.8 0.8"/>
            <geom name="right_foot" fromto="-0.05 0 -0.1 0.15 0 -0.1" size="0.05"/>
            <site name="right_foot" pos="0.05 0 -0.15" size="0.02"/>
          </body>
        </body>
      </body>
      <body name="left_thigh" pos="0 0 -0.2">
        <joint name="left_hip" range="-2.6 0.5"/>
        <geom name="left_thigh" fromto="0 0 0 0 0 -0.45" size="0.05" rgba="0.7 0.4 0.4 1"/>
        <body name="left_shin" pos="0 0 -0.45">
          <joint name="left_knee" range="-2.6 0"/>
          <geom name="left_shin" fromto="0 0 0 0 0 -0.45" size="0.04" rgba="0.7 0.4 0.4 1"/>
          <body name="left_foot" pos="0 0 -0.45">
            <joint name="left_ankle" range="-0.8 0.8"/>
            <geom name="left_foot" fromto="-0.05 0 -0.1 0.15 0 -0.1" size="0.05" rgba="0.7 0.4 0.4 1"/>
            <site name="left_foot" pos="0.05 0 -0.15" size="0.02"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="right_hip" joint="right_hip" gear="100"/>
    <motor name="right_knee" joint="right_knee" gear="80"/>
    <motor name="right_ankle" joint="right_ankle" gear="40"/>
    <motor name="left_hip" joint="left_hip" gear="100"/>
    <motor name="left_knee" joint="left_knee" gear="80"/>
    <motor name="left_ankle" joint="left_ankle" gear="40"/>
  </actuator>
</mujoco>
