<?xml version="1.0"?>
<!-- Kinova MICO (m1n6s200): 6-DoF arm, 2-finger hand. Written for primgrasp from the published
     figures collected in MICO_KINEMATICS.md (Kinovarobotics/kinova-ros noetic-devel,
     kinova_description: m1n6s200.xacro, kinova_common.xacro, kinova_finger_set.xacro,
     kinova_inertial.xacro; BSD-3-Clause, Kinova Robotics 2017).
     - Joint origins, axes, types and limits: sheet section 1.2 (arm) and 1.3 (fingers).
     - Collision geometry: boxes and cylinders sized from the link-mesh bounding boxes of
       section 1.4 (the meshes themselves are not used).
     - Masses and centres of mass: section 1.5. The inertia tensors there are rough cylinder
       approximations for Gazebo; a uniform placeholder is written here (planning uses none).
     - end_effector: z = approach (out of the palm toward the fingertips), x = closing axis
       (finger 2 toward finger 1), section 2.
     Units: metres, radians, kg. Continuous joints carry no position limit, as in the source. -->
<robot name="m1n6s200">
  <link name="root"/>
  <joint name="connect_root_and_world" type="fixed">
    <parent link="root"/>
    <child link="m1n6s200_link_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="m1n6s200_link_base">
    <!-- upright tube about z, 0 .. 0.1568 -->
    <inertial>
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <mass value="0.46784"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0784" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0413" length="0.1568"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_1" type="continuous">
    <parent link="m1n6s200_link_base"/>
    <child link="m1n6s200_link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="40" velocity="0.628319"/>
  </joint>
  <link name="m1n6s200_link_1">
    <!-- shoulder, hangs along -z from joint_1 -->
    <inertial>
      <origin xyz="0 -0.002 -0.0605" rpy="0 0 0"/>
      <mass value="0.7477"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.07995" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0413" length="0.1599"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_2" type="revolute">
    <parent link="m1n6s200_link_1"/>
    <child link="m1n6s200_link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.872665" upper="5.410521" effort="80" velocity="0.628319"/>
  </joint>
  <link name="m1n6s200_link_2">
    <!-- upper arm along -y; bounding box x +-41.3, y -331.3..41.3, z -43.8..0 mm -->
    <inertial>
      <origin xyz="0 -0.145 -0.0076" rpy="0 0 0"/>
      <mass value="0.85968"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.145 -0.0219" rpy="0 0 0"/>
      <geometry><box size="0.0826 0.3726 0.0438"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_3" type="revolute">
    <parent link="m1n6s200_link_2"/>
    <child link="m1n6s200_link_3"/>
    <origin xyz="0 -0.29 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.610865" upper="5.67232" effort="40" velocity="0.628319"/>
  </joint>
  <link name="m1n6s200_link_3">
    <!-- forearm along +y; x +-41.3, y -41.3..123.1, z -43.0..22.9 mm -->
    <inertial>
      <origin xyz="0 0.0463 -0.0065" rpy="0 0 0"/>
      <mass value="0.606"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0409 -0.01005" rpy="0 0 0"/>
      <geometry><box size="0.0826 0.1644 0.0659"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_4" type="continuous">
    <parent link="m1n6s200_link_3"/>
    <child link="m1n6s200_link_4"/>
    <origin xyz="0 0.1231 -0.0086" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.837758"/>
  </joint>
  <link name="m1n6s200_link_4">
    <!-- wrist; x +-31.5, y -52.7..31.5, z -91.4..0 mm -->
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.0106 -0.0457" rpy="0 0 0"/>
      <geometry><box size="0.063 0.0842 0.0914"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_5" type="continuous">
    <parent link="m1n6s200_link_4"/>
    <child link="m1n6s200_link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.837758"/>
  </joint>
  <link name="m1n6s200_link_5">
    <!-- wrist (same mesh as link_4) -->
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.0106 -0.0457" rpy="0 0 0"/>
      <geometry><box size="0.063 0.0842 0.0914"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_6" type="continuous">
    <parent link="m1n6s200_link_5"/>
    <child link="m1n6s200_link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="0.837758"/>
  </joint>
  <link name="m1n6s200_link_6">
    <!-- hand; x +-31.5, y +-54.3, z -120.4..0 mm -->
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.78"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0602" rpy="0 0 0"/>
      <geometry><box size="0.063 0.1086 0.1204"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_end_effector" type="fixed">
    <parent link="m1n6s200_link_6"/>
    <child link="m1n6s200_end_effector"/>
    <origin xyz="0 0 -0.16" rpy="3.141592653589793 0 1.5707963267948966"/>
  </joint>
  <link name="m1n6s200_end_effector">
    <!-- tool frame: z approach, x closing axis -->
  </link>
  <joint name="m1n6s200_joint_finger_1" type="revolute">
    <parent link="m1n6s200_link_6"/>
    <child link="m1n6s200_link_finger_1"/>
    <origin xyz="-0.0025 0.03095 -0.11482" rpy="-1.570796327 0.649262481663582 1.5707963267949"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.51" effort="2" velocity="1"/>
  </joint>
  <link name="m1n6s200_link_finger_1">
    <!-- proximal phalanx; x -7.3..50.6, y -21.3..5.2, z +-11.5 mm -->
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0.02165 -0.00805 0" rpy="0 0 0"/>
      <geometry><box size="0.0579 0.0265 0.023"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_tip_1" type="revolute">
    <parent link="m1n6s200_link_finger_1"/>
    <child link="m1n6s200_link_finger_tip_1"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="2" effort="2" velocity="1"/>
  </joint>
  <link name="m1n6s200_link_finger_tip_1">
    <!-- distal phalanx; x -9.5..43.7, y -14.6..5.5, z +-11.3 mm -->
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0.0171 -0.00455 0" rpy="0 0 0"/>
      <geometry><box size="0.0532 0.0201 0.0226"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_2" type="revolute">
    <parent link="m1n6s200_link_6"/>
    <child link="m1n6s200_link_finger_2"/>
    <origin xyz="-0.0025 -0.03095 -0.11482" rpy="-1.570796327 0.649262481663582 -1.5707963267949"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.51" effort="2" velocity="1"/>
  </joint>
  <link name="m1n6s200_link_finger_2">
    <!-- proximal phalanx; x -7.3..50.6, y -21.3..5.2, z +-11.5 mm -->
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0.02165 -0.00805 0" rpy="0 0 0"/>
      <geometry><box size="0.0579 0.0265 0.023"/></geometry>
    </collision>
  </link>
  <joint name="m1n6s200_joint_finger_tip_2" type="revolute">
    <parent link="m1n6s200_link_finger_2"/>
    <child link="m1n6s200_link_finger_tip_2"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="2" effort="2" velocity="1"/>
  </joint>
  <link name="m1n6s200_link_finger_tip_2">
    <!-- distal phalanx; x -9.5..43.7, y -14.6..5.5, z +-11.3 mm -->
    <inertial>
      <origin xyz="0.022 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <collision>
      <origin xyz="0.0171 -0.00455 0" rpy="0 0 0"/>
      <geometry><box size="0.0532 0.0201 0.0226"/></geometry>
    </collision>
  </link>
</robot>
