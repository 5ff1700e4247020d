rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    bridge_monitor.bridge_length: '30.0'
    bridge_monitor.bridge_start: '20.0'
    bridge_monitor.format: '1'
    bridge_monitor.pass_count: '1'
    bridge_monitor.pass_start_ns: '0'
    bridge_monitor.vehicle_count: '4'
  duration:
    nanoseconds: 6350000000
  files:
  - duration:
      nanoseconds: 6350000000
    message_count: 1664
    path: seed_bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 1664
  relative_file_paths:
  - seed_bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  version: 9
