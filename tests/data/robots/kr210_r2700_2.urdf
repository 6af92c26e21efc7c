<?xml version="1.0"?>
<!-- KUKA KR 210 R2700-2, kinematics only: the joint origins, axes, ranges and speeds of KUKA's ROS 2
     description (kroshu/kuka_robot_descriptions, kuka_quantec_support/urdf/kr210_r2700_2_macro.xacro),
     without meshes or inertias. A1 points down (rpy pi about X), as KUKA defines it. -->
<robot name="kr210_r2700_2">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="flange"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="-3.141592653589793 0 0"/><axis xyz="0 0 1"/>
    <limit effort="7290" lower="-3.2288591161895095" upper="3.2288591161895095" velocity="2.0384"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.33 0 -0.645" rpy="1.5707963267948963 0 0"/><axis xyz="0 0 1"/>
    <limit effort="8910" lower="-2.443460952792061" upper="-0.08726646259971647" velocity="1.9451"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="1.15 0 0" rpy="0 0 -1.5707963267948963"/><axis xyz="0 0 1"/>
    <limit effort="6988" lower="-2.0943951023931953" upper="2.9321531433504737" velocity="1.9547687622336491"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.115 0 0" rpy="1.5707963267948963 0 0"/><axis xyz="0 0 1"/>
    <limit effort="2274" lower="-6.1086523819801535" upper="6.1086523819801535" velocity="3.12413936106985"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 -1.22" rpy="-1.5707963267948963 0 0"/><axis xyz="0 0 1"/>
    <limit effort="1398" lower="-2.181661564992912" upper="2.181661564992912" velocity="3.0019663134302466"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948963 0 0"/><axis xyz="0 0 1"/>
    <limit effort="781" lower="-6.1086523819801535" upper="6.1086523819801535" velocity="3.839724354387525"/>
  </joint>
  <joint name="link6-flange" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0 0 -0.215" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
