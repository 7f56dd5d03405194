<?xml version="1.0"?>
<!--
  The paper's planar two-link arm (toptour.PlanarTwoLink, textbook model) as a URDF, for tests.

  l1 = 1.0 m, l2 = 0.8 m; point masses m1 = 1.5 kg at the end of link 1 and m2 = 2.5 kg at the
  end of link 2 (zero rotational inertia about the mass point).

  Plane and gravity: pinocchio's default gravity is -z (-9.81 m/s^2), so the arm moves in the
  world x-z plane: both joints turn about -y, which takes +x towards +z. The planar model's
  (x, y) is this robot's (x, z), its gravity along -y is gravity along -z here, and its joint
  angles (from +x, counter-clockwise towards +y) are these joints' angles.
-->
<robot name="planar_2r">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="140" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="140" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
