<?xml version="1.0"?>
<!-- A Sarcos-Primus-class hydraulic humanoid: the one robot description of this project.
     Read by host-sim (the plant) and, through codegen, by the controller.
     Frames: x forward, y left, z up; joint angles 0 = legs straight, torso upright.
     Numbers are ESTIMATES for a ~95 kg, ~1.6 m humanoid unless a source is named: the paper
     (Stephens & Atkeson 2010) gives no link data. Inertias are those of uniform boxes or
     cylinders of the stated size and mass (physically consistent by construction).
     Arms and head are lumped into the torso (the controller does not actuate them). -->
<robot name="primus">
  <!-- pelvis with the hydraulic manifold: 16 kg box 0.22 x 0.30 x 0.20 m (estimate); the floating base; the IMU sits here -->
  <link name="pelvis">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="16.0"/>
      <inertia ixx="0.173333" ixy="0" ixz="0" iyy="0.117867" iyz="0" izz="0.184533"/>
    </inertial>
  </link>
  <!-- torso pitch/roll intermediate links: 0.5 kg, 8 cm cubes (estimate) -->
  <link name="torso_pitch_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000533" ixy="0" ixz="0" iyy="0.000533" iyz="0" izz="0.000533"/>
    </inertial>
  </link>
  <!--  -->
  <link name="torso_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000533" ixy="0" ixz="0" iyy="0.000533" iyz="0" izz="0.000533"/>
    </inertial>
  </link>
  <!-- upper body with lumped arms and head: 45 kg box 0.25 x 0.40 x 0.60 m centred 0.28 m above the waist (estimate) -->
  <link name="torso">
    <inertial>
      <origin xyz="0.0000 0.0000 0.2800" rpy="0 0 0"/>
      <mass value="45.0"/>
      <inertia ixx="1.950000" ixy="0" ixz="0" iyy="1.584375" iyz="0" izz="0.834375"/>
    </inertial>
  </link>
  <joint name="torso_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="torso_pitch_link"/>
    <origin xyz="0.0000 0.0000 0.1500" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.8" effort="200" velocity="3"/>
  </joint>
  <joint name="torso_roll" type="revolute">
    <parent link="torso_pitch_link"/>
    <child link="torso_roll_link"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="200" velocity="3"/>
  </joint>
  <joint name="torso_yaw" type="revolute">
    <parent link="torso_roll_link"/>
    <child link="torso"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="150" velocity="3"/>
  </joint>
  <!-- left leg: hip yaw/roll links 1.0 / 1.5 kg (estimate) -->
  <link name="l_hip_yaw_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001067" ixy="0" ixz="0" iyy="0.001067" iyz="0" izz="0.001067"/>
    </inertial>
  </link>
  <!--  -->
  <link name="l_hip_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002500" ixy="0" ixz="0" iyy="0.002500" iyz="0" izz="0.002500"/>
    </inertial>
  </link>
  <!-- thigh: 8 kg cylinder r 0.07 m, 0.42 m long (estimate) -->
  <link name="l_thigh">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.127400" ixy="0" ixz="0" iyy="0.127400" iyz="0" izz="0.019600"/>
    </inertial>
  </link>
  <!-- shank: 4 kg cylinder r 0.05 m, 0.42 m long (estimate) -->
  <link name="l_shank">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.061300" ixy="0" ixz="0" iyy="0.061300" iyz="0" izz="0.005000"/>
    </inertial>
  </link>
  <!-- ankle pitch/roll intermediate link 0.5 kg (estimate) -->
  <link name="l_ankle_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000300" ixy="0" ixz="0" iyy="0.000300" iyz="0" izz="0.000300"/>
    </inertial>
  </link>
  <!-- foot: 1.5 kg box 0.23 x 0.12 x 0.05 m, sole 0.08 m below the ankle axis, 2 cm forward (estimate; the issue's foot size); 6-axis F/T at the ankle -->
  <link name="l_foot">
    <inertial>
      <origin xyz="0.0200 0.0000 -0.0550" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002112" ixy="0" ixz="0" iyy="0.006925" iyz="0" izz="0.008412"/>
    </inertial>
  </link>
  <joint name="l_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="l_hip_yaw_link"/>
    <origin xyz="0.0000 0.1000 -0.0800" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="150" velocity="4"/>
  </joint>
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_yaw_link"/>
    <child link="l_hip_roll_link"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="300" velocity="4"/>
  </joint>
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_roll_link"/>
    <child link="l_thigh"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="0.5" effort="300" velocity="5"/>
  </joint>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <origin xyz="0.0000 0.0000 -0.4200" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.3" effort="300" velocity="6"/>
  </joint>
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_shank"/>
    <child link="l_ankle_link"/>
    <origin xyz="0.0000 0.0000 -0.4200" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.6" effort="200" velocity="5"/>
  </joint>
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_link"/>
    <child link="l_foot"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="150" velocity="5"/>
  </joint>
  <link name="l_sole"/>
  <joint name="l_sole_joint" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="0.0200 0.0000 -0.0800" rpy="0 0 0"/>
  </joint>
  <!-- right leg: hip yaw/roll links 1.0 / 1.5 kg (estimate) -->
  <link name="r_hip_yaw_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001067" ixy="0" ixz="0" iyy="0.001067" iyz="0" izz="0.001067"/>
    </inertial>
  </link>
  <!--  -->
  <link name="r_hip_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002500" ixy="0" ixz="0" iyy="0.002500" iyz="0" izz="0.002500"/>
    </inertial>
  </link>
  <!-- thigh: 8 kg cylinder r 0.07 m, 0.42 m long (estimate) -->
  <link name="r_thigh">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.127400" ixy="0" ixz="0" iyy="0.127400" iyz="0" izz="0.019600"/>
    </inertial>
  </link>
  <!-- shank: 4 kg cylinder r 0.05 m, 0.42 m long (estimate) -->
  <link name="r_shank">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.061300" ixy="0" ixz="0" iyy="0.061300" iyz="0" izz="0.005000"/>
    </inertial>
  </link>
  <!-- ankle pitch/roll intermediate link 0.5 kg (estimate) -->
  <link name="r_ankle_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000300" ixy="0" ixz="0" iyy="0.000300" iyz="0" izz="0.000300"/>
    </inertial>
  </link>
  <!-- foot: 1.5 kg box 0.23 x 0.12 x 0.05 m, sole 0.08 m below the ankle axis, 2 cm forward (estimate; the issue's foot size); 6-axis F/T at the ankle -->
  <link name="r_foot">
    <inertial>
      <origin xyz="0.0200 0.0000 -0.0550" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002112" ixy="0" ixz="0" iyy="0.006925" iyz="0" izz="0.008412"/>
    </inertial>
  </link>
  <joint name="r_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="r_hip_yaw_link"/>
    <origin xyz="0.0000 -0.1000 -0.0800" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="150" velocity="4"/>
  </joint>
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_yaw_link"/>
    <child link="r_hip_roll_link"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="300" velocity="4"/>
  </joint>
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_roll_link"/>
    <child link="r_thigh"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="0.5" effort="300" velocity="5"/>
  </joint>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <origin xyz="0.0000 0.0000 -0.4200" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.3" effort="300" velocity="6"/>
  </joint>
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_shank"/>
    <child link="r_ankle_link"/>
    <origin xyz="0.0000 0.0000 -0.4200" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.6" effort="200" velocity="5"/>
  </joint>
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_link"/>
    <child link="r_foot"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="150" velocity="5"/>
  </joint>
  <link name="r_sole"/>
  <joint name="r_sole_joint" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole"/>
    <origin xyz="0.0200 0.0000 -0.0800" rpy="0 0 0"/>
  </joint>
</robot>
