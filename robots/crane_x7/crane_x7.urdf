<?xml version="1.0"?>
<!-- Generated from robot.toml by retouch_console.robot.description. Do not edit. -->
<robot name="crane_x7">
  <material name="white"><color rgba="0.93 0.93 0.92 1"/></material>
  <material name="dark"><color rgba="0.22 0.23 0.25 1"/></material>
  <link name="base_link">
  </link>
  <link name="mounting_plate">
    <visual><origin xyz="0 0 0.0025" rpy="0 0 0"/><geometry><box size="0.14 0.14 0.005"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.0025" rpy="0 0 0"/><geometry><box size="0.14 0.14 0.005"/></geometry></collision>
  </link>
  <link name="shoulder_fixed_part">
    <inertial>
      <origin xyz="-0.00673 -1e-06 0.0179" rpy="0 0 0"/>
      <mass value="0.388"/>
      <inertia ixx="0.000325" ixy="1.2e-09" ixz="-4.71e-05" iyy="0.000483" iyz="1.95e-08" izz="0.000586"/>
    </inertial>
    <visual><origin xyz="-0.01 0 0.014" rpy="0 0 0"/><geometry><box size="0.09 0.07 0.028"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.01 0 0.014" rpy="0 0 0"/><geometry><box size="0.09 0.07 0.028"/></geometry></collision>
    <visual><origin xyz="0 0 0.032" rpy="0 0 0"/><geometry><cylinder radius="0.033" length="0.008"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.032" rpy="0 0 0"/><geometry><cylinder radius="0.033" length="0.008"/></geometry></collision>
  </link>
  <link name="shoulder_revolute_part">
    <inertial>
      <origin xyz="0.000243 -0.000105 0.047" rpy="0 0 0"/>
      <mass value="0.253"/>
      <inertia ixx="0.000179" ixy="-7.32e-08" ixz="8.89e-07" iyy="0.000176" iyz="6.23e-07" izz="8.96e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.036 0.046 0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.036 0.046 0.05"/></geometry></collision>
    <visual><origin xyz="0 0 0.003" rpy="0 0 0"/><geometry><box size="0.05 0.064 0.006"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.003" rpy="0 0 0"/><geometry><box size="0.05 0.064 0.006"/></geometry></collision>
    <visual><origin xyz="0 0.03 0.036" rpy="0 0 0"/><geometry><box size="0.04 0.004 0.064"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0.03 0.036" rpy="0 0 0"/><geometry><box size="0.04 0.004 0.064"/></geometry></collision>
    <visual><origin xyz="0 -0.03 0.036" rpy="0 0 0"/><geometry><box size="0.04 0.004 0.064"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 -0.03 0.036" rpy="0 0 0"/><geometry><box size="0.04 0.004 0.064"/></geometry></collision>
  </link>
  <link name="upper_arm_fixed_part">
    <inertial>
      <origin xyz="3.1e-05 1.9e-05 0.0342" rpy="0 0 0"/>
      <mass value="0.136"/>
      <inertia ixx="0.000168" ixy="4e-07" ixz="2.05e-08" iyy="0.000134" iyz="-6.24e-08" izz="9.62e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.024" length="0.052"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.024" length="0.052"/></geometry></collision>
    <visual><origin xyz="0 0 0.036" rpy="0 0 0"/><geometry><box size="0.044 0.034 0.05"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.036" rpy="0 0 0"/><geometry><box size="0.044 0.034 0.05"/></geometry></collision>
  </link>
  <link name="upper_arm_revolute_part">
    <inertial>
      <origin xyz="-0.0137 -8.1e-05 0.0952" rpy="0 0 0"/>
      <mass value="0.321"/>
      <inertia ixx="0.00182" ixy="7.54e-07" ixz="-3.73e-05" iyy="0.00188" iyz="4.15e-06" izz="0.000159"/>
    </inertial>
    <visual><origin xyz="-0.004 0 0.035" rpy="0 0 0"/><geometry><box size="0.04 0.036 0.07"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="-0.004 0 0.035" rpy="0 0 0"/><geometry><box size="0.04 0.036 0.07"/></geometry></collision>
    <visual><origin xyz="-0.01 0 0.115" rpy="0 0 0"/><geometry><box size="0.05 0.044 0.09"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.01 0 0.115" rpy="0 0 0"/><geometry><box size="0.05 0.044 0.09"/></geometry></collision>
    <visual><origin xyz="0 0 0.185" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.048"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.185" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.048"/></geometry></collision>
  </link>
  <link name="lower_arm_fixed_part">
    <inertial>
      <origin xyz="-0.00939 6.4e-05 0.0804" rpy="0 0 0"/>
      <mass value="0.222"/>
      <inertia ixx="0.000489" ixy="-8.29e-08" ixz="-3.9e-06" iyy="0.000503" iyz="-2.82e-06" izz="0.000114"/>
    </inertial>
    <visual><origin xyz="-0.004 0 0.012" rpy="0 0 0"/><geometry><box size="0.044 0.052 0.024"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.004 0 0.012" rpy="0 0 0"/><geometry><box size="0.044 0.052 0.024"/></geometry></collision>
    <visual><origin xyz="-0.008 0 0.07" rpy="0 0 0"/><geometry><box size="0.036 0.046 0.09"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="-0.008 0 0.07" rpy="0 0 0"/><geometry><box size="0.036 0.046 0.09"/></geometry></collision>
  </link>
  <link name="lower_arm_revolute_part">
    <inertial>
      <origin xyz="-8.4e-05 0.000462 0.0637" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.00029" ixy="1e-07" ixz="-4.77e-07" iyy="0.000257" iyz="-1.69e-05" izz="8.75e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0375" rpy="0 0 0"/><geometry><cylinder radius="0.022" length="0.075"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0375" rpy="0 0 0"/><geometry><cylinder radius="0.022" length="0.075"/></geometry></collision>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.034 0.046 0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.034 0.046 0.05"/></geometry></collision>
  </link>
  <link name="wrist">
    <inertial>
      <origin xyz="0.0061 0.000826 -0.00355" rpy="0 0 0"/>
      <mass value="0.14"/>
      <inertia ixx="4.01e-05" ixy="-6.39e-07" ixz="-2.91e-06" iyy="7.35e-05" iyz="4.9e-07" izz="6.13e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.018" length="0.05"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.018" length="0.05"/></geometry></collision>
    <visual><origin xyz="0.004 0 0.01" rpy="0 0 0"/><geometry><box size="0.036 0.028 0.016"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.004 0 0.01" rpy="0 0 0"/><geometry><box size="0.036 0.028 0.016"/></geometry></collision>
  </link>
  <link name="gripper_base">
    <inertial>
      <origin xyz="0.000108 -0.00103 0.0208" rpy="0 0 0"/>
      <mass value="0.121"/>
      <inertia ixx="3.2e-05" ixy="-9.45e-08" ixz="2.61e-07" iyy="4.14e-05" iyz="3.88e-07" izz="4.29e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.003" rpy="0 0 0"/><geometry><cylinder radius="0.02" length="0.006"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.003" rpy="0 0 0"/><geometry><cylinder radius="0.02" length="0.006"/></geometry></collision>
    <visual><origin xyz="0 0 0.015" rpy="0 0 0"/><geometry><box size="0.046 0.034 0.018"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.015" rpy="0 0 0"/><geometry><box size="0.046 0.034 0.018"/></geometry></collision>
  </link>
  <link name="gripper_finger_a">
    <inertial>
      <origin xyz="-0.00265 0.00354 0.0269" rpy="0 0 0"/>
      <mass value="0.0158"/>
      <inertia ixx="1.01e-05" ixy="9.89e-08" ixz="-1.97e-07" iyy="6.24e-06" iyz="-5.37e-07" izz="4.95e-06"/>
    </inertial>
    <visual><origin xyz="0.006 0 0.03" rpy="0 0 0"/><geometry><box size="0.006 0.022 0.058"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.006 0 0.03" rpy="0 0 0"/><geometry><box size="0.006 0.022 0.058"/></geometry></collision>
  </link>
  <link name="gripper_finger_b">
    <inertial>
      <origin xyz="0.00301 0.00285 0.0309" rpy="0 0 0"/>
      <mass value="0.0139"/>
      <inertia ixx="7.48e-06" ixy="-6.34e-08" ixz="3.61e-07" iyy="4.37e-06" iyz="-2.28e-07" izz="4.09e-06"/>
    </inertial>
    <visual><origin xyz="-0.006 0 0.03" rpy="0 0 0"/><geometry><box size="0.006 0.022 0.058"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.006 0 0.03" rpy="0 0 0"/><geometry><box size="0.006 0.022 0.058"/></geometry></collision>
  </link>
  <joint name="mounting_plate_mount" type="fixed">
    <parent link="base_link"/><child link="mounting_plate"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="shoulder_fixed_part_mount" type="fixed">
    <parent link="mounting_plate"/><child link="shoulder_fixed_part"/>
    <origin xyz="0 0 0.005" rpy="0 0 0"/>
  </joint>
  <joint name="shoulder_pan" type="revolute">
    <parent link="shoulder_fixed_part"/><child link="shoulder_revolute_part"/>
    <origin xyz="0 0 0.036" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.74016693" upper="2.74016693" effort="10" velocity="4.8171"/>
    <dynamics damping="0.04" friction="0.02"/>
  </joint>
  <joint name="shoulder_tilt" type="revolute">
    <parent link="shoulder_revolute_part"/><child link="upper_arm_fixed_part"/>
    <origin xyz="0 0 0.064" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.57079633" upper="1.57079633" effort="10" velocity="4.8171"/>
    <dynamics damping="0.2" friction="0.02"/>
  </joint>
  <joint name="upper_arm_twist" type="revolute">
    <parent link="upper_arm_fixed_part"/><child link="upper_arm_revolute_part"/>
    <origin xyz="0 0 0.065" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.74016693" upper="2.74016693" effort="4" velocity="4.8171"/>
    <dynamics damping="0.05" friction="0.02"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm_revolute_part"/><child link="lower_arm_fixed_part"/>
    <origin xyz="0 0 0.185" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.77507351" upper="0" effort="4" velocity="4.8171"/>
    <dynamics damping="0.15" friction="0.02"/>
  </joint>
  <joint name="lower_arm_twist" type="revolute">
    <parent link="lower_arm_fixed_part"/><child link="lower_arm_revolute_part"/>
    <origin xyz="0 0 0.121" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.74016693" upper="2.74016693" effort="4" velocity="4.8171"/>
    <dynamics damping="0.012" friction="0.01"/>
  </joint>
  <joint name="wrist_tilt" type="revolute">
    <parent link="lower_arm_revolute_part"/><child link="wrist"/>
    <origin xyz="0 0 0.129" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.57079633" upper="1.57079633" effort="4" velocity="4.8171"/>
    <dynamics damping="0.02" friction="0.01"/>
  </joint>
  <joint name="wrist_twist" type="revolute">
    <parent link="wrist"/><child link="gripper_base"/>
    <origin xyz="0 0 0.019" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.91469985" upper="2.91469985" effort="4" velocity="4.8171"/>
    <dynamics damping="0.017" friction="0.01"/>
  </joint>
  <joint name="gripper_finger_a" type="revolute">
    <parent link="gripper_base"/><child link="gripper_finger_a"/>
    <origin xyz="-0.012 0 0.024" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.0872664626" upper="1.57079633" effort="4" velocity="4.8171"/>
    <dynamics damping="0.01" friction="0.01"/>
  </joint>
  <joint name="gripper_finger_b" type="revolute">
    <parent link="gripper_base"/><child link="gripper_finger_b"/>
    <origin xyz="0.012 0 0.024" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.0872664626" upper="1.57079633" effort="4" velocity="4.8171"/>
    <dynamics damping="0.01" friction="0"/>
    <mimic joint="gripper_finger_a" multiplier="1" offset="0"/>
  </joint>
</robot>
