<?xml version="1.0"?>
<!-- UR10 from the published standard D-H values: link i is the D-H frame i-1 turned by joint i. -->
<robot name="ur10">
  <kinecal base_link="base_link" tip_link="flange" kind="pose"/>
  <link name="world"/>
  <link name="base_link"/>
  <joint name="world_fixed" type="fixed"><parent link="world"/><child link="base_link"/></joint>
  <link name="link1"><inertial><mass value="7.1"/><origin xyz="0.021 -0.027 0.1273"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link2"><inertial><mass value="12.7"/><origin xyz="-0.232 0.0 0.158"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link3"><inertial><mass value="4.27"/><origin xyz="-0.33229999999999993 0.0 0.068"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link4"><inertial><mass value="2.0"/><origin xyz="0.0 -0.018 0.170941"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link5"><inertial><mass value="2.0"/><origin xyz="0.0 0.018 0.1087"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link6"><inertial><mass value="0.365"/><origin xyz="0.0 0.0 0.06620000000000001"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder_pan" type="revolute"><parent link="base_link"/><child link="link1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <joint name="shoulder_lift" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.0 0 0.1273" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <joint name="elbow" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="-0.612 0 0.0" rpy="0.0 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <joint name="wrist_1" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="-0.5722999999999999 0 0.0" rpy="0.0 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <joint name="wrist_2" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0.0 0 0.163941" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <joint name="wrist_3" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0.0 0 0.1157" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <link name="flange"/>
  <joint name="flange_fixed" type="fixed"><parent link="link6"/><child link="flange"/><origin xyz="0.0 0 0.0922" rpy="0 0 0"/></joint>
</robot>
