<?xml version="1.0"?>
<!-- The 3-DOF direct-drive arm of Lee, Kwon and Choi as fixed in docs/theory.md section 4: joint 1 a vertical waist axis carrying a body of 0.0243 kg m^2 about it (its 1 kg mass sits on the axis and has no effect); joints 2, 3 horizontal, positive q lifts the link; links 2, 3 uniform slender rods of 0.782 kg and 0.23 m; q2 = 0 is link 2 horizontal, q3 is relative to link 2; the tool frame is the tip of link 3. Torque limits (not given in the paper) 100 N m; velocity limits (not given either) 1000 rad/s, i.e. none. -->
<robot name="lkc3">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="waist"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100.0" velocity="1000.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="waist">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01215" ixy="0" ixz="0" iyy="0.01215" iyz="0" izz="0.0243"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="waist"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100.0" velocity="1000.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.115 0 0" rpy="0 0 0"/>
      <mass value="0.782"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.003447316666666667" iyz="0" izz="0.003447316666666667"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.23 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100.0" velocity="1000.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.115 0 0" rpy="0 0 0"/>
      <mass value="0.782"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.003447316666666667" iyz="0" izz="0.003447316666666667"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.23 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
