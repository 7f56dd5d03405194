<?xml version="1.0"?>
<!--
  A six-axis arm with UR5-like kinematic and inertial parameters, written for toptour's
  examples and tests (not a vendor model; no meshes, no collision geometry).

  Where the numbers come from:
  * Kinematics: the UR5's published DH parameters (Universal Robots, "DH parameters for
    calculations of kinematics and dynamics"): d1 = 0.089159, a2 = 0.425, a3 = 0.39225,
    d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 (m), laid out with the joint offsets of the
    ros-industrial ur_description UR5 model (shoulder 0.13585, elbow -0.1197, wrist 1 0.093 m
    along the joint axes; 0.13585 - 0.1197 + 0.093 = d4).
  * Masses (kg): UR's published link masses 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879.
  * Inertia tensors: uniform solid cylinders about each link's centre of mass (as in
    ur_description): I_axial = m r^2 / 2, I_transverse = m (3 r^2 + L^2) / 12, with the
    radius r and length L given per link below. Centres of mass at the middle of the upper arm
    and forearm (0.2125 and 0.196125 m along the link), at the joint axis for the others.
  * Limits: effort 150 N·m (joints 1-3) and 28 N·m (joints 4-6), speed 3.15 rad/s, positions
    +-2 pi (elbow +-pi), as in ur_description.
  * Tool: a 1.0 kg drill spindle (cylinder r = 0.03 m, L = 0.12 m) on the flange; the tool
    frame "drill_tip" is 0.12 m out of the flange along the flange's z axis ("tool0").

  The base frame has z up; pinocchio's default gravity (-9.81 m/s^2 along -z) applies.
-->
<robot name="ur5_like">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00443333" ixy="0" ixz="0" iyy="0.00443333" iyz="0" izz="0.0072"/>
    </inertial>
  </link>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <link name="shoulder_link">
    <!-- cylinder r = 0.06, L = 0.15, axis z -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0102675" ixy="0" ixz="0" iyy="0.0102675" iyz="0" izz="0.00666"/>
    </inertial>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <link name="upper_arm_link">
    <!-- cylinder r = 0.06, L = 0.425, axis z (along the link) -->
    <inertial>
      <origin xyz="0 0 0.2125" rpy="0 0 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.133886" ixy="0" ixz="0" iyy="0.133886" iyz="0" izz="0.0151074"/>
    </inertial>
  </link>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.15"/>
  </joint>
  <link name="forearm_link">
    <!-- cylinder r = 0.06, L = 0.39225, axis z (along the link) -->
    <inertial>
      <origin xyz="0 0 0.196125" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.0312168" ixy="0" ixz="0" iyy="0.0312168" iyz="0" izz="0.004095"/>
    </inertial>
  </link>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.15"/>
  </joint>
  <link name="wrist_1_link">
    <!-- cylinder r = 0.06, L = 0.12, axis y (the joint axis) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0025599" ixy="0" ixz="0" iyy="0.0021942" iyz="0" izz="0.0025599"/>
    </inertial>
  </link>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.15"/>
  </joint>
  <link name="wrist_2_link">
    <!-- cylinder r = 0.06, L = 0.12, axis z (the joint axis) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0025599" ixy="0" ixz="0" iyy="0.0025599" iyz="0" izz="0.0021942"/>
    </inertial>
  </link>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.15"/>
  </joint>
  <link name="wrist_3_link">
    <!-- cylinder r = 0.0375, L = 0.0345, axis y (the joint axis) -->
    <inertial>
      <origin xyz="0 0.065 0" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="8.46959e-05" ixy="0" ixz="0" iyy="0.000132117" iyz="0" izz="8.46959e-05"/>
    </inertial>
  </link>

  <!-- the flange frame: z out of the flange -->
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <link name="tool0">
    <!-- drill spindle: cylinder r = 0.03, L = 0.12, axis z, centre 0.06 m out of the flange -->
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001425" ixy="0" ixz="0" iyy="0.001425" iyz="0" izz="0.00045"/>
    </inertial>
  </link>

  <joint name="drill_tip_joint" type="fixed">
    <parent link="tool0"/>
    <child link="drill_tip"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <link name="drill_tip"/>
</robot>
