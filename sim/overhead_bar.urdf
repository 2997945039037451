<?xml version="1.0"?>
<!-- A bar 0.30 m above the table, spanning it across: the unmodelled obstacle of
     sim/table_cup_obstacle.yaml. The origin is the bar's centre. -->
<robot name="overhead_bar">
  <link name="bar">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><box size="0.05 0.80 0.03"/></geometry>
      <material name="grey"><color rgba="0.45 0.45 0.45 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0"/>
      <geometry><box size="0.05 0.80 0.03"/></geometry>
    </collision>
  </link>
</robot>
