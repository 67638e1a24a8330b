<?xml version="1.0"?>
<!--
  A 7-joint variant of urdf/er10l_c10.urdf, for trying librectify and the
  simulator on a kinematically redundant arm: the ER10L-C10 estimate with an
  upper-arm roll joint (joint_2b, about the upper arm's own axis, 0.29 m above
  J2) that splits the upper arm into two links of half its mass. Every other
  number is the ER10L-C10 file's, with its sources there. Not a real robot.
-->
<robot name="er10l_7dof">

  <!-- Pedestal. Mass 50 kg: estimate (no source gives it; the ER15-1400 export
       has a 100 kg placeholder); it is fixed, so it has no dynamic effect.
       Cylinder r 0.16 m, h 0.25 m: estimate from the J1 height 0.430 m. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <mass value="50.0"/>
      <!-- cylinder m=50, r=0.16, L=0.25 along z -->
      <inertia ixx="0.580417" ixy="0" ixz="0" iyy="0.580417" iyz="0" izz="0.64"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.16" length="0.25"/></geometry>
    </collision>
  </link>

  <!-- J1 at 0.430 m above the floor (ER15-1400); limits +-170 deg; speed 195 deg/s (estimate). -->
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.430" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- effort 600 N m: estimate (acceleration only, no gravity load) -->
    <limit lower="-2.967060" upper="2.967060" effort="600" velocity="3.4034"/>
  </joint>

  <!-- Turret carrying J2. Mass 54.5 kg (ER15-1400). Box 0.38 x 0.30 x 0.30 m
       from the pedestal top (z = -0.18 in this frame) to above the
       shoulder: estimate. -->
  <link name="link_1">
    <inertial>
      <origin xyz="0.07 0 -0.03" rpy="0 0 0"/>
      <mass value="54.5"/>
      <!-- box m=54.5, 0.38 x 0.30 x 0.30 -->
      <inertia ixx="0.8175" ixy="0" ixz="0" iyy="1.06457" iyz="0" izz="1.06457"/>
    </inertial>
    <collision>
      <origin xyz="0.07 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.38 0.30 0.30"/></geometry>
    </collision>
  </link>

  <!-- J2: shoulder offset 0.180 m (ER15-1400); axis -y so positive q2 tilts the
       arm forward; limits -160 / +90 deg; speed 185 deg/s (estimate). -->
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.180 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- effort 1000 N m: estimate, 2 x the 500 N m gravity torque outstretched -->
    <limit lower="-2.792527" upper="1.570796" effort="1000" velocity="3.2289"/>
  </joint>

  <!-- Upper arm, J2 to J3 (0.580 m). Mass 11.1 kg (ER15-1400). Box
       0.12 x 0.14 x 0.70 m: estimate. -->
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.145" rpy="0 0 0"/>
      <mass value="5.55"/>
      <!-- box m=5.55, 0.12 x 0.14 x 0.35 -->
      <inertia ixx="0.06573" ixy="0" ixz="0" iyy="0.06331" iyz="0" izz="0.01573"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.145" rpy="0 0 0"/>
      <geometry><box size="0.12 0.14 0.33"/></geometry>
    </collision>
  </link>

  <!-- joint_2b: upper-arm roll, about the upper arm's axis (z at q = 0). -->
  <joint name="joint_2b" type="revolute">
    <parent link="link_2"/>
    <child link="link_2b"/>
    <origin xyz="0 0 0.290" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" effort="300" velocity="3.4034"/>
  </joint>

  <link name="link_2b">
    <inertial>
      <origin xyz="0 0 0.145" rpy="0 0 0"/>
      <mass value="5.55"/>
      <inertia ixx="0.06573" ixy="0" ixz="0" iyy="0.06331" iyz="0" izz="0.01573"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.145" rpy="0 0 0"/>
      <geometry><box size="0.12 0.14 0.33"/></geometry>
    </collision>
  </link>

  <!-- J3: upper arm 0.580 m (ER15-1400); limits -85 / +175 deg; speed 205 deg/s (estimate). -->
  <joint name="joint_3" type="revolute">
    <parent link="link_2b"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.290" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- effort 400 N m: estimate, 2 x the 175 N m gravity torque outstretched -->
    <limit lower="-1.483530" upper="3.054326" effort="400" velocity="3.5779"/>
  </joint>

  <!-- Elbow housing with the wrist motors. Mass 25.0 kg (ER15-1400). Box
       0.30 x 0.18 x 0.30 m around J3 and the J4 bearing: estimate. -->
  <link name="link_3">
    <inertial>
      <origin xyz="0.02 0 0.08" rpy="0 0 0"/>
      <mass value="25.0"/>
      <!-- box m=25.0, 0.30 x 0.18 x 0.30 -->
      <inertia ixx="0.255" ixy="0" ixz="0" iyy="0.375" iyz="0" izz="0.255"/>
    </inertial>
    <collision>
      <origin xyz="0.02 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.30 0.18 0.30"/></geometry>
    </collision>
  </link>

  <!-- J4 (forearm roll): elbow offset 0.160 m (ER15-1400); limits +-190 deg;
       speed 390 deg/s (estimate). -->
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.160" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <!-- effort 60 N m: estimate, about 2 x the wrist load moment -->
    <limit lower="-3.316126" upper="3.316126" effort="60" velocity="6.8068"/>
  </joint>

  <!-- Forearm, J4 to J5 (0.640 m). Mass 10.8 kg (ER15-1400). Cylinder r 0.06 m,
       L 0.56 m along x: estimate. -->
  <link name="link_4">
    <inertial>
      <origin xyz="0.30 0 0" rpy="0 0 0"/>
      <mass value="10.8"/>
      <!-- cylinder m=10.8, r=0.06, L=0.56 along x -->
      <inertia ixx="0.01944" ixy="0" ixz="0" iyy="0.29196" iyz="0" izz="0.29196"/>
    </inertial>
    <collision>
      <origin xyz="0.30 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.56"/></geometry>
    </collision>
  </link>

  <!-- J5 (wrist bend): forearm 0.640 m (ER15-1400); limits +-130 deg; speed
       355 deg/s (estimate). -->
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.640 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- effort 60 N m: estimate, about 2 x the wrist load moment -->
    <limit lower="-2.268928" upper="2.268928" effort="60" velocity="6.1959"/>
  </joint>

  <!-- Wrist housing. Mass 4.5 kg (ER15-1400). Box 0.14 x 0.11 x 0.11 m: estimate. -->
  <link name="link_5">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="4.5"/>
      <!-- box m=4.5, 0.14 x 0.11 x 0.11 -->
      <inertia ixx="0.009075" ixy="0" ixz="0" iyy="0.0118875" iyz="0" izz="0.0118875"/>
    </inertial>
    <collision>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <geometry><box size="0.14 0.11 0.11"/></geometry>
    </collision>
  </link>

  <!-- J6 (flange roll): wrist to flange 0.116 m (ER15-1400); limits +-360 deg;
       speed 475 deg/s (estimate). -->
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.116 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <!-- effort 30 N m: estimate, about 2 x the torsional load of an offset tool -->
    <limit lower="-6.283185" upper="6.283185" effort="30" velocity="8.2903"/>
  </joint>

  <!-- Flange; its origin is the flange face. Mass 0.3 kg (ER15-1400). Disc
       r 0.04 m, 0.02 m thick behind the face: estimate. -->
  <link name="link_6">
    <inertial>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <!-- cylinder m=0.3, r=0.04, L=0.02 along x -->
      <inertia ixx="0.00024" ixy="0" ixz="0" iyy="0.00013" iyz="0" izz="0.00013"/>
    </inertial>
    <collision>
      <origin xyz="-0.01 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
  </link>

  <!-- Flange frame, z out of the flange (rpy 0 pi/2 0, as ROS-Industrial's tool0). -->
  <joint name="link_6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>

  <!-- The torch and sensor weigh about 3 kg in all (estimate: such a tool
       adds 2-4 kg at the flange). They are split over tool0 (adapter plate 0.2 kg),
       sensor_tool (torch neck + laser sensor 2.75 kg) and tcp (contact tip
       0.05 kg) so that every link carries real mass. -->

  <!-- Tool adapter plate on the flange. Disc r 0.04 m, 0.01 m thick: estimate. -->
  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <mass value="0.2"/>
      <!-- cylinder m=0.2, r=0.04, L=0.01 along z -->
      <inertia ixx="8.16667e-05" ixy="0" ixz="0" iyy="8.16667e-05" iyz="0" izz="0.00016"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.01"/></geometry>
    </collision>
  </link>

  <joint name="tool0-sensor_tool" type="fixed">
    <parent link="tool0"/>
    <child link="sensor_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- Torch neck with the laser seam sensor clamped to it. Envelope box
       0.08 x 0.08 x 0.12 m from 0.01 to 0.13 m along tool0 z: estimate. -->
  <link name="sensor_tool">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="2.75"/>
      <!-- box m=2.75, 0.08 x 0.08 x 0.12 -->
      <inertia ixx="0.00476667" ixy="0" ixz="0" iyy="0.00476667" iyz="0" izz="0.00293333"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.12"/></geometry>
    </collision>
  </link>

  <!-- Torch TCP 0.150 m out along tool0 z: estimate (typical straight
       torch stick-out; the paper does not give it). -->
  <joint name="sensor_tool-tcp" type="fixed">
    <parent link="sensor_tool"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.150" rpy="0 0 0"/>
  </joint>

  <!-- Tool-centre point; the frame sits at the contact-tip end. Contact tip:
       cylinder r 0.006 m, 0.02 m long, ending at the TCP: estimate. -->
  <link name="tcp">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <!-- cylinder m=0.05, r=0.006, L=0.02 along z -->
      <inertia ixx="2.11667e-06" ixy="0" ixz="0" iyy="2.11667e-06" iyz="0" izz="9e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.02"/></geometry>
    </collision>
  </link>

</robot>
