<?xml version="1.0"?>
<!--
The paper's two-link arm (Debbache, Bennia and Golea 2007, Sec. 5; docs/method.md §1.1) as a URDF: point
masses m1 = m2 = 1 kg at the ends of massless links l1 = l2 = 1 m, both joints about y, the arm
pointing up (+z) at q = 0. The URDF's joint angles are relative: theta1 = q1, theta2 = q2 - q1,
where q1, q2 are the paper's absolute angles from the upward vertical (models/README.md).
MIT licence, as nnadapt.
-->
<robot name="two_link">
  <link name="base" />
  <link name="link1">
    <inertial>
      <origin xyz="0 0 1" rpy="0 0 0" />
      <mass value="1" />
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0" />
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 1" rpy="0 0 0" />
      <mass value="1" />
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0" />
    </inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base" />
    <child link="link1" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1" />
    <child link="link2" />
    <origin xyz="0 0 1" rpy="0 0 0" />
    <axis xyz="0 1 0" />
  </joint>
</robot>
