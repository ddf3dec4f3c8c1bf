<!-- Octopus arm (NIPS 2014 GPS's octopus task; our own design after the octopus-arm benchmark's
     description): a planar, muscular hydrostat in water, in the x-y plane. A base hinge ("base",
     the first edge's angle) and 12 segments of 0.1 m at rest (1.2 m in all), each with a bend
     hinge ("bend_i", +-0.8 rad, a torsional spring) and a stretch slide along the segment
     ("stretch_i", +-0.04 m, a linear spring to the rest length): nq = nv = 25, a 50-dimensional
     state. Muscles: per segment a dorsal and a ventral longitudinal muscle, each a fixed tendon
     (stretch -/+ 0.03 bend) pulled by a motor with control in [0, 1] (up to 6 N of
     contraction); a base motor (+-2 N*m). 25 actuators. Site "tip" at the arm's end. Water:
     density 1000, viscosity 0.001; no gravity, no contacts. Euler at 0.01 s; control period 5
     substeps. Every range states `limited` (MuJoCo 2.2.2). -->
<mujoco model="octopus">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 0" density="1000" viscosity="0.001"/>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true" range="-0.8 0.8" damping="0.05" stiffness="0.2" armature="0.001"/>
    <geom type="capsule" contype="0" conaffinity="0" density="1000" rgba="0.75 0.35 0.45 1"/>
    <motor ctrllimited="true" ctrlrange="0 1"/>
  </default>
  <worldbody>
    <camera name="top" pos="0.5 0.3 2.4" xyaxes="1 0 0 0 1 0" fovy="60"/>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.1" size="3 3 0.1" rgba="0.3 0.45 0.6 1"/>
    <site name="target" pos="0.6 0.6 0" size="0.04" rgba="0.2 0.8 0.2 1"/>
    <geom name="mount" type="sphere" size="0.05" pos="0 0 0" rgba="0.4 0.4 0.4 1"/>
    <body name="seg0" pos="0 0 0">
      <joint name="base" range="-3.1 3.1" stiffness="0" damping="0.2"/>
      <joint name="bend0"/>
      <joint name="stretch0" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
      <geom name="seg0" fromto="0 0 0 0.1 0 0" size="0.035"/>
      <body name="seg1" pos="0.1 0 0">
        <joint name="bend1"/>
        <joint name="stretch1" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
        <geom name="seg1" fromto="0 0 0 0.1 0 0" size="0.033"/>
        <body name="seg2" pos="0.1 0 0">
          <joint name="bend2"/>
          <joint name="stretch2" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
          <geom name="seg2" fromto="0 0 0 0.1 0 0" size="0.031"/>
          <body name="seg3" pos="0.1 0 0">
            <joint name="bend3"/>
            <joint name="stretch3" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
            <geom name="seg3" fromto="0 0 0 0.1 0 0" size="0.029"/>
            <body name="seg4" pos="0.1 0 0">
              <joint name="bend4"/>
              <joint name="stretch4" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
              <geom name="seg4" fromto="0 0 0 0.1 0 0" size="0.027"/>
              <body name="seg5" pos="0.1 0 0">
                <joint name="bend5"/>
                <joint name="stretch5" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                <geom name="seg5" fromto="0 0 0 0.1 0 0" size="0.025"/>
                <body name="seg6" pos="0.1 0 0">
                  <joint name="bend6"/>
                  <joint name="stretch6" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                  <geom name="seg6" fromto="0 0 0 0.1 0 0" size="0.023"/>
                  <body name="seg7" pos="0.1 0 0">
                    <joint name="bend7"/>
                    <joint name="stretch7" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                    <geom name="seg7" fromto="0 0 0 0.1 0 0" size="0.021"/>
                    <body name="seg8" pos="0.1 0 0">
                      <joint name="bend8"/>
                      <joint name="stretch8" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                      <geom name="seg8" fromto="0 0 0 0.1 0 0" size="0.019"/>
                      <body name="seg9" pos="0.1 0 0">
                        <joint name="bend9"/>
                        <joint name="stretch9" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                        <geom name="seg9" fromto="0 0 0 0.1 0 0" size="0.017"/>
                        <body name="seg10" pos="0.1 0 0">
                          <joint name="bend10"/>
                          <joint name="stretch10" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                          <geom name="seg10" fromto="0 0 0 0.1 0 0" size="0.015"/>
                          <body name="seg11" pos="0.1 0 0">
                            <joint name="bend11"/>
                            <joint name="stretch11" type="slide" axis="1 0 0" range="-0.04 0.04" stiffness="30" damping="1" armature="0.01"/>
                            <geom name="seg11" fromto="0 0 0 0.1 0 0" size="0.013"/>
                            <site name="tip" pos="0.1 0 0" size="0.02"/>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="dorsal0"><joint joint="stretch0" coef="1"/><joint joint="bend0" coef="-0.03"/></fixed>
    <fixed name="ventral0"><joint joint="stretch0" coef="1"/><joint joint="bend0" coef="0.03"/></fixed>
    <fixed name="dorsal1"><joint joint="stretch1" coef="1"/><joint joint="bend1" coef="-0.03"/></fixed>
    <fixed name="ventral1"><joint joint="stretch1" coef="1"/><joint joint="bend1" coef="0.03"/></fixed>
    <fixed name="dorsal2"><joint joint="stretch2" coef="1"/><joint joint="bend2" coef="-0.03"/></fixed>
    <fixed name="ventral2"><joint joint="stretch2" coef="1"/><joint joint="bend2" coef="0.03"/></fixed>
    <fixed name="dorsal3"><joint joint="stretch3" coef="1"/><joint joint="bend3" coef="-0.03"/></fixed>
    <fixed name="ventral3"><joint joint="stretch3" coef="1"/><joint joint="bend3" coef="0.03"/></fixed>
    <fixed name="dorsal4"><joint joint="stretch4" coef="1"/><joint joint="bend4" coef="-0.03"/></fixed>
    <fixed name="ventral4"><joint joint="stretch4" coef="1"/><joint joint="bend4" coef="0.03"/></fixed>
    <fixed name="dorsal5"><joint joint="stretch5" coef="1"/><joint joint="bend5" coef="-0.03"/></fixed>
    <fixed name="ventral5"><joint joint="stretch5" coef="1"/><joint joint="bend5" coef="0.03"/></fixed>
    <fixed name="dorsal6"><joint joint="stretch6" coef="1"/><joint joint="bend6" coef="-0.03"/></fixed>
    <fixed name="ventral6"><joint joint="stretch6" coef="1"/><joint joint="bend6" coef="0.03"/></fixed>
    <fixed name="dorsal7"><joint joint="stretch7" coef="1"/><joint joint="bend7" coef="-0.03"/></fixed>
    <fixed name="ventral7"><joint joint="stretch7" coef="1"/><joint joint="bend7" coef="0.03"/></fixed>
    <fixed name="dorsal8"><joint joint="stretch8" coef="1"/><joint joint="bend8" coef="-0.03"/></fixed>
    <fixed name="ventral8"><joint joint="stretch8" coef="1"/><joint joint="bend8" coef="0.03"/></fixed>
    <fixed name="dorsal9"><joint joint="stretch9" coef="1"/><joint joint="bend9" coef="-0.03"/></fixed>
    <fixed name="ventral9"><joint joint="stretch9" coef="1"/><joint joint="bend9" coef="0.03"/></fixed>
    <fixed name="dorsal10"><joint joint="stretch10" coef="1"/><joint joint="bend10" coef="-0.03"/></fixed>
    <fixed name="ventral10"><joint joint="stretch10" coef="1"/><joint joint="bend10" coef="0.03"/></fixed>
    <fixed name="dorsal11"><joint joint="stretch11" coef="1"/><joint joint="bend11" coef="-0.03"/></fixed>
    <fixed name="ventral11"><joint joint="stretch11" coef="1"/><joint joint="bend11" coef="0.03"/></fixed>
  </tendon>
  <actuator>
    <motor name="base" joint="base" ctrlrange="-1 1" gear="2"/>
    <motor name="dorsal0" tendon="dorsal0" gear="-6"/>
    <motor name="ventral0" tendon="ventral0" gear="-6"/>
    <motor name="dorsal1" tendon="dorsal1" gear="-6"/>
    <motor name="ventral1" tendon="ventral1" gear="-6"/>
    <motor name="dorsal2" tendon="dorsal2" gear="-6"/>
    <motor name="ventral2" tendon="ventral2" gear="-6"/>
    <motor name="dorsal3" tendon="dorsal3" gear="-6"/>
    <motor name="ventral3" tendon="ventral3" gear="-6"/>
    <motor name="dorsal4" tendon="dorsal4" gear="-6"/>
    <motor name="ventral4" tendon="ventral4" gear="-6"/>
    <motor name="dorsal5" tendon="dorsal5" gear="-6"/>
    <motor name="ventral5" tendon="ventral5" gear="-6"/>
    <motor name="dorsal6" tendon="dorsal6" gear="-6"/>
    <motor name="ventral6" tendon="ventral6" gear="-6"/>
    <motor name="dorsal7" tendon="dorsal7" gear="-6"/>
    <motor name="ventral7" tendon="ventral7" gear="-6"/>
    <motor name="dorsal8" tendon="dorsal8" gear="-6"/>
    <motor name="ventral8" tendon="ventral8" gear="-6"/>
    <motor name="dorsal9" tendon="dorsal9" gear="-6"/>
    <motor name="ventral9" tendon="ventral9" gear="-6"/>
    <motor name="dorsal10" tendon="dorsal10" gear="-6"/>
    <motor name="ventral10" tendon="ventral10" gear="-6"/>
    <motor name="dorsal11" tendon="dorsal11" gear="-6"/>
    <motor name="ventral11" tendon="ventral11" gear="-6"/>
  </actuator>
</mujoco>
