<!-- The 3-DOF direct-drive arm of Lee, Kwon and Choi as fixed in docs/theory.md section 4: joint 1 a vertical waist axis carrying a body of 0.0243 kg m^2 about it (its 1 kg mass sits on the axis and has no effect); joints 2, 3 horizontal, positive q lifts the link; links 2, 3 uniform slender rods of 0.782 kg and 0.23 m; q2 = 0 is link 2 horizontal, q3 is relative to link 2; the tool frame is the tip of link 3. Torque limits (not given in the paper) 100 N m; velocity limits (not given either) 1000 rad/s, i.e. none. MuJoCo version: The same chain with every body strictly physical, as MuJoCo requires. -->
<mujoco model="lkc3">
  <compiler angle="radian"/>
  <worldbody>
    <body name="waist" pos="0 0 0" quat="1.0 0 0 0">
      <joint name="joint1" type="hinge" axis="0 0 1.0" range="-3.141592653589793 3.141592653589793" actuatorfrcrange="-100.0 100.0" armature="0" damping="0" frictionloss="0"/>
      <inertial pos="0 0 0" mass="1.0" fullinertia="0.01215 0.01215 0.0243 0 0 0"/>
      <body name="link2" pos="0 0 0" quat="1.0 0 0 0">
        <joint name="joint2" type="hinge" axis="0 -1.0 0" range="-3.141592653589793 3.141592653589793" actuatorfrcrange="-100.0 100.0" armature="0" damping="0" frictionloss="0"/>
        <inertial pos="0.115 0 0" mass="0.782" fullinertia="1e-06 0.003447316666666667 0.003447316666666667 0 0 0"/>
        <body name="link3" pos="0.23 0 0" quat="1.0 0 0 0">
          <joint name="joint3" type="hinge" axis="0 -1.0 0" range="-3.141592653589793 3.141592653589793" actuatorfrcrange="-100.0 100.0" armature="0" damping="0" frictionloss="0"/>
          <inertial pos="0.115 0 0" mass="0.782" fullinertia="1e-06 0.003447316666666667 0.003447316666666667 0 0 0"/>
          <site name="tool" pos="0.23 0 0" quat="1.0 0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
