<?xml version="1.0"?>
<!--
  KUKA KR6 R900 sixx: the built-in model of ompl-tamp (load_arm("kr6")); needs no external data.

  Kinematics: the manufacturer's published dimensions (KUKA KR AGILUS sixx specification, KR6 R900):
  axis 2 at 400 mm above the mounting face and 25 mm forward of axis 1, upper arm 455 mm, elbow
  offset 35 mm, forearm 420 mm to the wrist centre, wrist centre to flange 80 mm.  These are the
  OPW parameters a1 = 0.025, a2 = -0.035, b = 0, c1 = 0.400, c2 = 0.455, c3 = 0.420, c4 = 0.080 (m)
  that robots/arm/ik_opw.py derives from any URDF.  Joint limits and speeds are the datasheet's
  (A1 +-170, A2 -190/+45, A3 -120/+156, A4 +-185, A5 +-120, A6 +-350 deg; 360, 300, 360, 381, 388,
  615 deg/s).  Joint axes and link frames follow the ROS-Industrial kuka_experimental convention, so
  joint values mean the same as on the ERICA example's URDF.

  Collision geometry: an APPROXIMATION by 40 boxes and cylinders (slabs across each link, split at
  the elbow and wrist forks; cylinders about the joint axes for the rounded hubs and the forearm),
  sized to enclose the ROS-Industrial collision meshes of the KR6 R900 sixx with a 2 mm margin;
  tests/test_builtin_kr6.py checks that every mesh vertex lies inside when the shared ERICA data
  is present.  The primitives are larger than the meshes (conservative): of uniformly random
  configurations 6 % more report a self-collision, mostly with the elbow folded past 130 deg, and
  in cells C and D fewer task points are reachable (150 points: 0.75 and 0.56 of them, against 0.83
  and 0.66 with the meshes; A and B are the same).  kr6_r900.srdf filters the self-collision
  pairs.  Units: metres, radians.
-->
<robot name="kr6_r900">
  <link name="base_link">
    <collision><origin xyz="-0.057 0 0.091" rpy="0 0 0"/><geometry><box size="0.332 0.218 0.182"/></geometry></collision>
    <collision><origin xyz="-0.043 0 0.19" rpy="0 0 0"/><geometry><box size="0.306 0.22 0.024"/></geometry></collision>
    <collision><origin xyz="-0.0355 0 0.21" rpy="0 0 0"/><geometry><box size="0.291 0.22 0.024"/></geometry></collision>
    <collision><origin xyz="-0.0325 0 0.23" rpy="0 0 0"/><geometry><box size="0.267 0.204 0.024"/></geometry></collision>
    <collision><origin xyz="-0.075 0 0.2505" rpy="0 0 0"/><geometry><box size="0.152 0.114 0.025"/></geometry></collision>
  </link>
  <link name="link_1">
    <collision><origin xyz="0.0115 -0.001 -0.0485" rpy="0 0 0"/><geometry><box size="0.247 0.28 0.275"/></geometry></collision>
  </link>
  <link name="link_2">
    <collision><origin xyz="0.0055 -0.0035 0" rpy="0 0 0"/><geometry><box size="0.193 0.137 0.184"/></geometry></collision>
    <collision><origin xyz="0.13 0.001 0.0095" rpy="0 0 0"/><geometry><box size="0.064 0.136 0.143"/></geometry></collision>
    <collision><origin xyz="0.19 -0.001 0.017" rpy="0 0 0"/><geometry><box size="0.064 0.148 0.118"/></geometry></collision>
    <collision><origin xyz="0.245 -0.0015 0.015" rpy="0 0 0"/><geometry><box size="0.054 0.177 0.112"/></geometry></collision>
    <collision><origin xyz="0.285 -0.002 0.0135" rpy="0 0 0"/><geometry><box size="0.034 0.194 0.115"/></geometry></collision>
    <collision><origin xyz="0.31 -0.0015 0.012" rpy="0 0 0"/><geometry><box size="0.024 0.203 0.116"/></geometry></collision>
    <collision><origin xyz="0.3275 -0.0035 0.0105" rpy="0 0 0"/><geometry><box size="0.019 0.215 0.117"/></geometry></collision>
    <collision><origin xyz="0.34 -0.002 0.009" rpy="0 0 0"/><geometry><box size="0.014 0.232 0.118"/></geometry></collision>
    <collision><origin xyz="0.35 -0.074 0.008" rpy="0 0 0"/><geometry><box size="0.014 0.094 0.12"/></geometry></collision>
    <collision><origin xyz="0.35 0.0705 0.008" rpy="0 0 0"/><geometry><box size="0.014 0.087 0.12"/></geometry></collision>
    <collision><origin xyz="0.36 -0.083 0.0075" rpy="0 0 0"/><geometry><box size="0.014 0.08 0.125"/></geometry></collision>
    <collision><origin xyz="0.36 0.0785 0.0065" rpy="0 0 0"/><geometry><box size="0.014 0.071 0.125"/></geometry></collision>
    <collision><origin xyz="0.3725 -0.0895 0.0055" rpy="0 0 0"/><geometry><box size="0.019 0.073 0.129"/></geometry></collision>
    <collision><origin xyz="0.3725 0.083 0.005" rpy="0 0 0"/><geometry><box size="0.019 0.062 0.13"/></geometry></collision>
    <collision><origin xyz="0.39 -0.0915 0.004" rpy="0 0 0"/><geometry><box size="0.024 0.073 0.138"/></geometry></collision>
    <collision><origin xyz="0.39 0.0855 0.004" rpy="0 0 0"/><geometry><box size="0.024 0.063 0.138"/></geometry></collision>
    <collision><origin xyz="0.41 -0.093 0.002" rpy="0 0 0"/><geometry><box size="0.024 0.076 0.146"/></geometry></collision>
    <collision><origin xyz="0.41 0.0875 0.002" rpy="0 0 0"/><geometry><box size="0.024 0.065 0.146"/></geometry></collision>
    <collision><origin xyz="0.4375 -0.0935 0.0005" rpy="0 0 0"/><geometry><box size="0.039 0.077 0.153"/></geometry></collision>
    <collision><origin xyz="0.4375 0.0885 0" rpy="0 0 0"/><geometry><box size="0.039 0.069 0.154"/></geometry></collision>
    <collision><origin xyz="0.455 -0.094 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.078" length="0.078"/></geometry></collision>
    <collision><origin xyz="0.455 0.0885 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.092" length="0.069"/></geometry></collision>
  </link>
  <link name="link_3">
    <collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.103" length="0.14"/></geometry></collision>
    <collision><origin xyz="0.0785 0 0.014" rpy="0 0 0"/><geometry><box size="0.081 0.14 0.162"/></geometry></collision>
  </link>
  <link name="link_4">
    <collision><origin xyz="0.12 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.063" length="0.034"/></geometry></collision>
    <collision><origin xyz="0.1525 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.068" length="0.039"/></geometry></collision>
    <collision><origin xyz="0.215 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.08" length="0.094"/></geometry></collision>
    <collision><origin xyz="0.32 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.071" length="0.124"/></geometry></collision>
    <collision><origin xyz="0.4 -0.0345 0" rpy="0 0 0"/><geometry><box size="0.044 0.055 0.092"/></geometry></collision>
    <collision><origin xyz="0.42 -0.0445 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.044" length="0.033"/></geometry></collision>
    <collision><origin xyz="0.4 0.0455 -0.0005" rpy="0 0 0"/><geometry><box size="0.044 0.029 0.097"/></geometry></collision>
    <collision><origin xyz="0.42 0.045 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.055" length="0.028"/></geometry></collision>
  </link>
  <link name="link_5">
    <collision><origin xyz="0.02 -0.0005 0" rpy="0 0 0"/><geometry><box size="0.124 0.083 0.084"/></geometry></collision>
  </link>
  <link name="link_6">
    <!-- the flange disc: r 20 mm, 13.5 mm thick (+2 mm), behind the flange face (axis along link x) -->
    <collision><origin xyz="-0.00775 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.022" length="0.0155"/></geometry></collision>
  </link>
  <link name="tool0"/>
  <joint name="joint_a1" type="revolute">
    <origin xyz="0 0 0.400" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit effort="0" lower="-2.967060" upper="2.967060" velocity="6.283185"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-3.316126" upper="0.785398" velocity="5.235988"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <origin xyz="0.455 0 0" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.094395" upper="2.722714" velocity="6.283185"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit effort="0" lower="-3.228859" upper="3.228859" velocity="6.649704"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <origin xyz="0.420 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.094395" upper="2.094395" velocity="6.771877"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <origin xyz="0.080 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit effort="0" lower="-6.108652" upper="6.108652" velocity="10.733775"/>
  </joint>
  <joint name="joint_a6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.570796 0"/>
  </joint>
</robot>
