rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    navcert: '{"ins_solution": "free", "navcert_metadata_version": 1, "streams": {"gnss":
      {"alt_datum": "wgs84_ellipsoid", "clock": "utc", "clock_id": "sim:ins_recorder",
      "source": "sim GNSS"}, "ins": {"alt_datum": "wgs84_ellipsoid", "clock": "utc",
      "clock_id": "sim:ins_recorder", "source": "sim INS"}}}'
  duration:
    nanoseconds: 1199994000030
  files:
  - duration:
      nanoseconds: 1199994000030
    message_count: 12007
    path: flight_ros2.db3
    starting_time:
      nanoseconds_since_epoch: 1781510396753016235
  message_count: 12007
  relative_file_paths:
  - flight_ros2.db3
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1781510396753016235
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 2401
    topic_metadata:
      name: /ins/fix
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/NavSatFix
      type_description_hash: 
        RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
  - message_count: 2401
    topic_metadata:
      name: /ins/velocity
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  - message_count: 2401
    topic_metadata:
      name: /ins/imu
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 1201
    topic_metadata:
      name: /gnss/fix
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/NavSatFix
      type_description_hash: 
        RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
  - message_count: 1201
    topic_metadata:
      name: /gnss/velocity
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/TwistWithCovarianceStamped
      type_description_hash: 
        RIHS01_77b67434531e6529b7a0091357b186b6ebdb17fd9ffd3e0c7ce9d3fb11a44563
  - message_count: 1201
    topic_metadata:
      name: /gnss/status
      offered_qos_profiles: []
      serialization_format: cdr
      type: navcert_msgs/msg/GnssStatus
      type_description_hash: 
        RIHS01_ac1cbb64e4d921e7fa061d36e4b99eac68b9dac18e302739524382e60f7253b1
  - message_count: 1201
    topic_metadata:
      name: /gnss/time_reference
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/TimeReference
      type_description_hash: 
        RIHS01_dd66e84cf40bbb5d5a40472e6ecf2675a031334d4c426abdb2ad41801a8efc99
  version: 9
