<?xml version="1.0"?>
<!--
  iCub-like eyes for sim_head: a fixed head link, a common tilt platform and two panning eyes
  with ROS optical frames. Frames (REP 103): head x forward, y left, z up, origin at the
  midpoint of the 68 mm baseline. Each eye rotates about its camera's optical centre.

  Signs (sim_head.kinematics): eyes_tilt > 0 looks up (axis 0 -1 0); an eye pan > 0 turns the eye
  right (axis 0 0 -1). The commanded iCub DOFs map onto these joints as
    eyes_tilt = eyes_tilt,  left_eye_pan = version + vergence/2,  right_eye_pan = version - vergence/2
  with version in [-30, 30] deg and vergence in [0, 50] deg, hence the pan limits below.
  The links carry no visuals or collisions: the cameras sit inside them.
-->
<robot name="sim_head_icub_eyes">
  <link name="head">
    <inertial>
      <mass value="0.0"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <link name="eyes_tilt_link">
    <inertial>
      <mass value="0.01"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="eyes_tilt" type="revolute">
    <parent link="head"/>
    <child link="eyes_tilt_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5235987756" upper="0.5235987756" effort="10" velocity="10"/>
  </joint>

  <link name="left_eye">
    <inertial>
      <mass value="0.01"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="left_eye_pan" type="revolute">
    <parent link="eyes_tilt_link"/>
    <child link="left_eye"/>
    <origin xyz="0 0.034 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.5235987756" upper="0.9599310886" effort="10" velocity="10"/>
  </joint>
  <link name="left_camera_optical_frame">
    <inertial>
      <mass value="0.001"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>
  <joint name="left_camera_optical_joint" type="fixed">
    <parent link="left_eye"/>
    <child link="left_camera_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 -1.5707963268"/>
  </joint>

  <link name="right_eye">
    <inertial>
      <mass value="0.01"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="right_eye_pan" type="revolute">
    <parent link="eyes_tilt_link"/>
    <child link="right_eye"/>
    <origin xyz="0 -0.034 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.9599310886" upper="0.5235987756" effort="10" velocity="10"/>
  </joint>
  <link name="right_camera_optical_frame">
    <inertial>
      <mass value="0.001"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>
  <joint name="right_camera_optical_joint" type="fixed">
    <parent link="right_eye"/>
    <child link="right_camera_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 -1.5707963268"/>
  </joint>
</robot>
