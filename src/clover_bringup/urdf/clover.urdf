<?xml version="1.0"?>
<!-- The CLOVER laboratory demonstrator, minimal: the frames the stack's messages name (REP 105).
     base_link: the upper body, the plate carrying the electronics and the IMU (the paper's m5;
     the foot plate m1 moves against it along the linkage's axis of translation, z).
     imu_link: the BNO055 on that plate (frame_id of the driver's messages), x forward, y left,
     z up along the axis (REP 103). The paper gives no position of the IMU on the plate: the
     joint is the identity. The driver publishes it on /tf_static (the contract's
     names.IMU_MOUNT_*, held equal to this joint by src/clover_bringup/test/test_urdf.py; docs/interfaces.md,
     Frames); robot_state_publisher on a full ROS install reads the same here. -->
<robot name="clover">
  <link name="base_link"/>
  <link name="imu_link"/>
  <joint name="imu_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
