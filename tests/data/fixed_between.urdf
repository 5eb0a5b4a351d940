<?xml version="1.0"?>
<!-- test robot: fixed joints between moving bodies, off-centre rotated inertials, a prismatic and a skew axis -->
<robot name="fixed_between">
  <link name="base_link"></link>
  <link name="link1">
    <inertial>
      <origin xyz="-0.0829 -0.0526 0.0603" rpy="0.1643 -0.8117 -0.1337"/>
      <mass value="2.0"/>
      <inertia ixx="0.05577" ixy="0.001" ixz="-0.002" iyy="0.06855" iyz="0.0015" izz="0.04555"/>
    </inertial>
  </link>
  <link name="link1b">
    <inertial>
      <origin xyz="-0.0773 -0.0218 0.0033" rpy="-0.1387 0.1736 0.4757"/>
      <mass value="1.1"/>
      <inertia ixx="0.05731" ixy="0.001" ixz="-0.002" iyy="0.08419" iyz="0.0015" izz="0.06962"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.0392 -0.0415 -0.0997" rpy="0.9469 -0.4032 -0.3720"/>
      <mass value="1.7"/>
      <inertia ixx="0.06226" ixy="0.001" ixz="-0.002" iyy="0.07452" iyz="0.0015" izz="0.07907"/>
    </inertial>
  </link>
  <link name="link2b">
    <inertial>
      <origin xyz="0.0547 -0.0939 0.0414" rpy="-0.2515 -0.8183 0.3210"/>
      <mass value="0.6"/>
      <inertia ixx="0.05349" ixy="0.001" ixz="-0.002" iyy="0.08246" iyz="0.0015" izz="0.06555"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="-0.0404 0.0484 0.0444" rpy="-0.5626 0.6598 0.3153"/>
      <mass value="0.9"/>
      <inertia ixx="0.06995" ixy="0.001" ixz="-0.002" iyy="0.06445" iyz="0.0015" izz="0.08011"/>
    </inertial>
  </link>
  <link name="link3b">
    <inertial>
      <origin xyz="0.0517 0.0757 -0.0795" rpy="0.6995 -0.2121 -0.0406"/>
      <mass value="0.4"/>
      <inertia ixx="0.05962" ixy="0.001" ixz="-0.002" iyy="0.03753" iyz="0.0015" izz="0.05379"/>
    </inertial>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0.0742 -0.0449 0.0124" rpy="-0.2007 0.2258 -0.6067"/>
      <mass value="0.5"/>
      <inertia ixx="0.07996" ixy="0.001" ixz="-0.002" iyy="0.05730" iyz="0.0015" izz="0.05709"/>
    </inertial>
  </link>
  <link name="tool"></link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="5"/>
  </joint>
  <joint name="f1" type="fixed">
    <parent link="link1"/>
    <child link="link1b"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 0.2 0.1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1b"/>
    <child link="link2"/>
    <origin xyz="0.05 0 0.2" rpy="0 0.5 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="5"/>
  </joint>
  <joint name="f2" type="fixed">
    <parent link="link2"/>
    <child link="link2b"/>
    <origin xyz="0.4 0 0" rpy="-0.2 0.1 0.4"/>
  </joint>
  <joint name="j3" type="prismatic">
    <parent link="link2b"/>
    <child link="link3"/>
    <origin xyz="0 0.1 0" rpy="0 0 0.3"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="5"/>
  </joint>
  <joint name="f3" type="fixed">
    <parent link="link3"/>
    <child link="link3b"/>
    <origin xyz="0 0 0.15" rpy="0.5 -0.3 0.2"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="link3b"/>
    <child link="link4"/>
    <origin xyz="0.1 0 0" rpy="0.2 0 0"/>
    <axis xyz="0.3 0.5 0.8"/>
    <limit lower="-3" upper="3" effort="100" velocity="5"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link4"/>
    <child link="tool"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
</robot>
