<!-- 3D peg insertion: a 7-joint PR2-like right arm holding a peg, above a square hole.
     Written for this project from the description of cbfinn/gps' pr2_arm3d model
     (../shared/specs/gps_plato.md 6.1 and 9.7):
     joints in PR2 order (shoulder pan z, shoulder lift y, upper-arm roll x, elbow flex y,
     forearm roll x, wrist flex y, wrist roll x); base at (0, -0.188, 0); link lengths 0.1
     (pan -> lift), 0.4 upper arm, 0.321 forearm, 0.18 palm -> tool frame; armature 0.04;
     gravity off; RK4 at 0.01 s (5 substeps per 0.05 s control step); 7 torque motors +-100.
     Peg: cylinder along the tool z axis, length 0.3, radius 0.028, density 2000, sites at both
     ends ("peg_bottom", "peg_top"). Hole: floor top at z = -0.5 centred at (0, 0.3); square
     opening 0.066 x 0.066 (inner wall faces at x = +-0.033, y = 0.3 +- 0.033), walls from
     z = -0.5 to -0.4. Only peg <-> hole contacts are enabled (peg contype 2 / conaffinity 1,
     hole 1 / 1; the arm's links collide with nothing). Conditions move the arm base
     (body "base", Model::set_body_pos). -->
<mujoco model="peg3d">
  <compiler angle="radian" inertiafromgeom="true" coordinate="local" autolimits="false"/>
  <option timestep="0.01" gravity="0 0 0" integrator="RK4" iterations="20"/>
  <size nconmax="60" njmax="300"/>
  <default>
    <joint armature="0.04" damping="1" limited="true"/>
    <geom friction="0.5 0.1 0.1" margin="0.002" condim="1" contype="0" conaffinity="0" density="300"/>
    <motor ctrllimited="true" ctrlrange="-100 100"/>
  </default>
  <worldbody>
    <camera name="oblique" pos="1.3 -1.3 0.5" xyaxes="0.745 0.668 -0.000 -0.267 0.298 0.917" fovy="45"/>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="base" pos="0 -0.188 0">
      <geom name="base" type="capsule" fromto="0 0 -0.1 0 0 0.1" size="0.06"/>
      <joint name="shoulder_pan" type="hinge" axis="0 0 1" range="-2.2854 1.7146" damping="10"/>
      <body name="shoulder_lift_link" pos="0.1 0 0">
        <geom name="shoulder" type="capsule" fromto="0 -0.08 0 0 0.08 0" size="0.05"/>
        <joint name="shoulder_lift" type="hinge" axis="0 1 0" range="-0.5236 1.3963" damping="10"/>
        <body name="upper_arm" pos="0 0 0">
          <joint name="upper_arm_roll" type="hinge" axis="1 0 0" range="-3.9 0.8" damping="0.1"/>
          <geom name="upper_arm" type="capsule" fromto="0 0 0 0.4 0 0" size="0.04"/>
          <body name="forearm_link" pos="0.4 0 0">
            <joint name="elbow_flex" type="hinge" axis="0 1 0" range="-2.3213 0" damping="1"/>
            <geom name="elbow" type="capsule" fromto="0 -0.05 0 0 0.05 0" size="0.04"/>
            <body name="forearm" pos="0 0 0">
              <joint name="forearm_roll" type="hinge" axis="1 0 0" limited="false" damping="0.1"/>
              <geom name="forearm" type="capsule" fromto="0 0 0 0.321 0 0" size="0.035"/>
              <body name="wrist_link" pos="0.321 0 0">
                <joint name="wrist_flex" type="hinge" axis="0 1 0" range="-2.094 0" damping="0.1"/>
                <geom name="wrist" type="capsule" fromto="0 -0.03 0 0 0.03 0" size="0.03"/>
                <body name="palm" pos="0 0 0">
                  <joint name="wrist_roll" type="hinge" axis="1 0 0" limited="false" damping="0.1"/>
                  <geom name="palm" type="capsule" fromto="0 0 0 0.1 0 0" size="0.03"/>
                  <geom name="finger_l" type="capsule" fromto="0.1 0.03 0 0.17 0.03 0" size="0.01"/>
                  <geom name="finger_r" type="capsule" fromto="0.1 -0.03 0 0.17 -0.03 0" size="0.01"/>
                  <body name="tool" pos="0.18 0 0">
                    <geom name="peg" type="cylinder" fromto="0 0 -0.15 0 0 0.15" size="0.028" density="2000" contype="2" conaffinity="1" rgba="0.8 0.5 0.2 1"/>
                    <site name="peg_bottom" pos="0 0 -0.15" size="0.01"/>
                    <site name="peg_top" pos="0 0 0.15" size="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="hole" pos="0 0.3 0">
      <geom name="hole_floor" type="box" pos="0 0 -0.55" size="0.2 0.2 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <geom name="wall_px" type="box" pos="0.133 0 -0.45" size="0.1 0.233 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <geom name="wall_nx" type="box" pos="-0.133 0 -0.45" size="0.1 0.233 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <geom name="wall_py" type="box" pos="0 0.133 -0.45" size="0.033 0.1 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <geom name="wall_ny" type="box" pos="0 -0.133 -0.45" size="0.033 0.1 0.05" contype="1" conaffinity="1" rgba="0.4 0.4 0.8 1"/>
      <site name="hole_floor" pos="0 0 -0.5" size="0.01"/>
      <site name="hole_opening" pos="0 0 -0.4" size="0.01"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan"/>
    <motor name="shoulder_lift" joint="shoulder_lift"/>
    <motor name="upper_arm_roll" joint="upper_arm_roll"/>
    <motor name="elbow_flex" joint="elbow_flex"/>
    <motor name="forearm_roll" joint="forearm_roll"/>
    <motor name="wrist_flex" joint="wrist_flex"/>
    <motor name="wrist_roll" joint="wrist_roll"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.1 0.1 -1.54 -1.7 1.54 -0.2 0"/>
  </keyframe>
</mujoco>
