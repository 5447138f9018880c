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

  Collision geometry: an APPROXIMATION by 63 boxes and cylinders: slabs across each link (2-4 cm
  thick, split at the elbow and wrist forks), cylinders about the forearm axis and for the flange,
  each sized to enclose the ROS-Industrial collision meshes of the KR6 R900 sixx in that slab with a
  0.5 mm margin (scripts/fit_kr6_primitives.py regenerates them from the meshes;
  tests/test_builtin_kr6.py checks that every mesh vertex lies inside when the shared ERICA data
  is present).  The primitives are larger than the meshes (conservative): of uniformly random
  configurations 6.9 % report a self-collision against 2.2 % with the meshes (86 % of the extra ones
  with the elbow within 21 deg of a joint limit, folded onto the upper arm),
  and of 150 task points at pi/6 cells A-D reach 1.00, 0.87, 0.78, 0.58 (0.83 and 0.66 in C and D
  with the meshes).  kr6_r900.srdf filters the self-collision pairs.  Units: metres, radians.
-->
<robot name="kr6_r900">
  <link name="base_link">
    <collision><origin xyz="-0.057 0 0.0905" rpy="0 0 0"/><geometry><box size="0.33 0.216 0.181"/></geometry></collision>
    <collision><origin xyz="-0.043 0 0.19" rpy="0 0 0"/><geometry><box size="0.302 0.216 0.022"/></geometry></collision>
    <collision><origin xyz="-0.036 0 0.21" rpy="0 0 0"/><geometry><box size="0.288 0.216 0.022"/></geometry></collision>
    <collision><origin xyz="-0.0325 0 0.23" rpy="0 0 0"/><geometry><box size="0.265 0.202 0.022"/></geometry></collision>
    <collision><origin xyz="-0.075 0 0.2505" rpy="0 0 0"/><geometry><box size="0.15 0.112 0.023"/></geometry></collision>
  </link>
  <link name="link_1">
    <collision><origin xyz="0.0115 0 -0.1415" rpy="0 0 0"/><geometry><box size="0.245 0.25 0.085"/></geometry></collision>
    <collision><origin xyz="0.0095 -0.001 -0.05" rpy="0 0 0"/><geometry><box size="0.233 0.278 0.102"/></geometry></collision>
    <collision><origin xyz="0.019 -0.001 0.043" rpy="0 0 0"/><geometry><box size="0.188 0.278 0.088"/></geometry></collision>
  </link>
  <link name="link_2">
    <collision><origin xyz="-0.0745 -0.0045 -0.0005" rpy="0 0 0"/><geometry><box size="0.031 0.133 0.133"/></geometry></collision>
    <collision><origin xyz="0 -0.0045 0" rpy="0 0 0"/><geometry><box size="0.122 0.133 0.18"/></geometry></collision>
    <collision><origin xyz="0.08 -0.004 0.005" rpy="0 0 0"/><geometry><box size="0.042 0.134 0.158"/></geometry></collision>
    <collision><origin xyz="0.1295 0.0015 0.009" rpy="0 0 0"/><geometry><box size="0.061 0.133 0.14"/></geometry></collision>
    <collision><origin xyz="0.19 -0.001 0.0165" rpy="0 0 0"/><geometry><box size="0.062 0.144 0.115"/></geometry></collision>
    <collision><origin xyz="0.245 -0.0015 0.0155" rpy="0 0 0"/><geometry><box size="0.052 0.173 0.109"/></geometry></collision>
    <collision><origin xyz="0.285 -0.0015 0.0135" rpy="0 0 0"/><geometry><box size="0.032 0.191 0.111"/></geometry></collision>
    <collision><origin xyz="0.31 -0.0015 0.0115" rpy="0 0 0"/><geometry><box size="0.022 0.201 0.113"/></geometry></collision>
    <collision><origin xyz="0.3275 -0.004 0.0105" rpy="0 0 0"/><geometry><box size="0.017 0.212 0.113"/></geometry></collision>
    <collision><origin xyz="0.34 -0.0025 0.009" rpy="0 0 0"/><geometry><box size="0.012 0.229 0.116"/></geometry></collision>
    <collision><origin xyz="0.35 -0.074 0.008" rpy="0 0 0"/><geometry><box size="0.012 0.09 0.118"/></geometry></collision>
    <collision><origin xyz="0.35 0.0705 0.008" rpy="0 0 0"/><geometry><box size="0.012 0.083 0.118"/></geometry></collision>
    <collision><origin xyz="0.36 -0.0835 0.007" rpy="0 0 0"/><geometry><box size="0.012 0.077 0.122"/></geometry></collision>
    <collision><origin xyz="0.36 0.078 0.0065" rpy="0 0 0"/><geometry><box size="0.012 0.068 0.121"/></geometry></collision>
    <collision><origin xyz="0.3725 -0.0895 0.0055" rpy="0 0 0"/><geometry><box size="0.017 0.069 0.127"/></geometry></collision>
    <collision><origin xyz="0.3725 0.083 0.005" rpy="0 0 0"/><geometry><box size="0.017 0.058 0.128"/></geometry></collision>
    <collision><origin xyz="0.39 -0.0915 0.0035" rpy="0 0 0"/><geometry><box size="0.022 0.071 0.135"/></geometry></collision>
    <collision><origin xyz="0.39 0.085 0.0035" rpy="0 0 0"/><geometry><box size="0.022 0.06 0.135"/></geometry></collision>
    <collision><origin xyz="0.41 -0.0925 0.002" rpy="0 0 0"/><geometry><box size="0.022 0.073 0.142"/></geometry></collision>
    <collision><origin xyz="0.41 0.0875 0.0015" rpy="0 0 0"/><geometry><box size="0.022 0.063 0.143"/></geometry></collision>
    <collision><origin xyz="0.4375 -0.0935 0.0005" rpy="0 0 0"/><geometry><box size="0.037 0.075 0.151"/></geometry></collision>
    <collision><origin xyz="0.4375 0.088 0" rpy="0 0 0"/><geometry><box size="0.037 0.066 0.15"/></geometry></collision>
    <collision><origin xyz="0.4675 -0.0935 0" rpy="0 0 0"/><geometry><box size="0.027 0.075 0.15"/></geometry></collision>
    <collision><origin xyz="0.4675 0.0885 0" rpy="0 0 0"/><geometry><box size="0.027 0.065 0.15"/></geometry></collision>
    <collision><origin xyz="0.49 -0.092 0.0005" rpy="0 0 0"/><geometry><box size="0.022 0.072 0.141"/></geometry></collision>
    <collision><origin xyz="0.49 0.088 -0.0005" rpy="0 0 0"/><geometry><box size="0.022 0.064 0.141"/></geometry></collision>
    <collision><origin xyz="0.51 -0.0895 0" rpy="0 0 0"/><geometry><box size="0.022 0.067 0.12"/></geometry></collision>
    <collision><origin xyz="0.51 0.0865 0" rpy="0 0 0"/><geometry><box size="0.022 0.061 0.12"/></geometry></collision>
    <collision><origin xyz="0.525 -0.085 0.0015" rpy="0 0 0"/><geometry><box size="0.012 0.058 0.073"/></geometry></collision>
    <collision><origin xyz="0.532 0.082 0" rpy="0 0 0"/><geometry><box size="0.026 0.052 0.072"/></geometry></collision>
  </link>
  <link name="link_3">
    <collision><origin xyz="-0.063 0 0.0005" rpy="0 0 0"/><geometry><box size="0.028 0.136 0.119"/></geometry></collision>
    <collision><origin xyz="-0.035 0 0.003" rpy="0 0 0"/><geometry><box size="0.032 0.136 0.156"/></geometry></collision>
    <collision><origin xyz="0 0 0.0065" rpy="0 0 0"/><geometry><box size="0.042 0.136 0.169"/></geometry></collision>
    <collision><origin xyz="0.04 0 0.009" rpy="0 0 0"/><geometry><box size="0.042 0.136 0.168"/></geometry></collision>
    <collision><origin xyz="0.075 0 0.0205" rpy="0 0 0"/><geometry><box size="0.032 0.134 0.145"/></geometry></collision>
    <collision><origin xyz="0.1035 0 0.0305" rpy="0 0 0"/><geometry><box size="0.029 0.118 0.123"/></geometry></collision>
  </link>
  <link name="link_4">
    <collision><origin xyz="0.12 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.061" length="0.032"/></geometry></collision>
    <collision><origin xyz="0.1525 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.067" length="0.037"/></geometry></collision>
    <collision><origin xyz="0.215 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.079" length="0.092"/></geometry></collision>
    <collision><origin xyz="0.32 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.07" length="0.122"/></geometry></collision>
    <collision><origin xyz="0.39 -0.0345 0" rpy="0 0 0"/><geometry><box size="0.022 0.053 0.09"/></geometry></collision>
    <collision><origin xyz="0.39 0.0455 0" rpy="0 0 0"/><geometry><box size="0.022 0.027 0.094"/></geometry></collision>
    <collision><origin xyz="0.41 -0.0445 0" rpy="0 0 0"/><geometry><box size="0.022 0.033 0.086"/></geometry></collision>
    <collision><origin xyz="0.41 0.045 0" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.09"/></geometry></collision>
    <collision><origin xyz="0.43 -0.045 0" rpy="0 0 0"/><geometry><box size="0.022 0.03 0.082"/></geometry></collision>
    <collision><origin xyz="0.43 0.045 0" rpy="0 0 0"/><geometry><box size="0.022 0.026 0.088"/></geometry></collision>
    <collision><origin xyz="0.4475 -0.0445 0" rpy="0 0 0"/><geometry><box size="0.017 0.027 0.07"/></geometry></collision>
    <collision><origin xyz="0.4475 0.0435 0" rpy="0 0 0"/><geometry><box size="0.017 0.023 0.078"/></geometry></collision>
    <collision><origin xyz="0.458 -0.042 0.001" rpy="0 0 0"/><geometry><box size="0.008 0.02 0.04"/></geometry></collision>
    <collision><origin xyz="0.461 0.0425 -0.004" rpy="0 0 0"/><geometry><box size="0.014 0.019 0.058"/></geometry></collision>
  </link>
  <link name="link_5">
    <collision><origin xyz="-0.03 0 0" rpy="0 0 0"/><geometry><box size="0.022 0.08 0.07"/></geometry></collision>
    <collision><origin xyz="-0.01 0 0" rpy="0 0 0"/><geometry><box size="0.022 0.08 0.082"/></geometry></collision>
    <collision><origin xyz="0.02 0 0" rpy="0 0 0"/><geometry><box size="0.042 0.08 0.082"/></geometry></collision>
    <collision><origin xyz="0.0595 -0.0005 0" rpy="0 0 0"/><geometry><box size="0.041 0.077 0.074"/></geometry></collision>
  </link>
  <link name="link_6">
    <!-- the flange disc: r 20 mm, 13.5 mm thick behind the flange face (axis along link x), +0.5 mm -->
    <collision><origin xyz="-0.00675 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.0205" length="0.0145"/></geometry></collision>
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
