# Parameters of the bridge_monitor node graph (ROS 2 Jazzy), one section per node.
# Use: ros2 run bridge_monitor <node> --ros-args --params-file config/bridge_monitor.yaml
# The launch file passes this file to every node, and config/estimation.yaml (the estimator's settings,
# shared by the sync and estimator nodes) to those two. Units are SI (REP-103).
# "/**" would match every node; the sections below name each node so that a namespaced graph
# (-r __ns:=/bridge_a) still matches them through the "/**/" wildcard prefix.
/**/simulator:
  ros__parameters:
    scenario: intact              # scenario name or YAML path; "a,b,c" publishes a, b, c in turn
    # set: ["convoy.speed=12"]    # scenario overrides (KEY=VALUE), unset by default
    rate_factor: 1.0              # 1 = real time, 2 = twice as fast, 0 = as fast as possible (the sync node sets the pace: follow)
    passes: 1                     # passes to publish, cycling through the scenarios; 0 = forever
    pause_between_passes: 0.0     # sim time between passes [s]
    min_subscribers: 0            # wait for this many subscribers on every sensor topic first
    qos: reliable                 # sensor topics: reliable | sensor_data (best effort)
    use_sim_time: false           # the simulator is the /clock source

/**/sync:
  ros__parameters:
    vehicle_count: 4              # monitoring vehicles: topics vehicle_1 .. vehicle_4
    route: ""                     # route file (docs/vehicles.md): one pass per crossing of each of its bridges;
                                  # empty: the one bridge below (set route, or bridge_start/bridge_length)
    bridge_start: 20.0            # route position of the bridge start [m] (road.approach_length)
    bridge_length: 30.0           # span [m]
    margin: 1.0                   # window beyond each bridge end [m]; >= integration_margin_m (config/estimation.yaml,
                                  # the estimator's crop); margin / speed = latency
    extension: 0.5                # window widened by this much before the entry, and after the exit when the
                                  # counts need the set-membership fit (varying speed) [s]; >= the estimator's
    timeout: 1.0                  # a vehicle silent this long (stream time) drops the pass [s]; unheard live: after max(5 s, this)
    max_odom_step: 0.5            # an odometry step larger than this between samples is a jump [m]
    diagnostics_period: 1.0       # per-vehicle /diagnostics report period [s]
    stamp_jump: 1.0               # stamps this far behind/ahead: 4 in order = restart/pause, one alone refused [s]
    max_gap: 0.02                 # largest laser/odometry interval interpolated at an IMU stamp [s]
    laser_interpolation: cubic    # laser range at the IMU stamps: cubic | linear
    buffer: 10.0                  # stream time buffered per channel while waiting for the others, and rows of a
                                  # vehicle's next crossing held while the last waits for a lagging topic [s]
    max_rate: 5000.0              # most samples per channel in one second of stream time; the rest: flood [Hz]
    max_window: 120.0             # longest crossing window (a convoy stopped on the bridge is refused) [s]
    queue_depth: 10000            # KEEP_LAST depth of each sensor subscription
    convoy_id: ""                 # when set, frame ids must start with '<convoy_id>/'
    imu_topic: vehicle_{i}/imu    # per-vehicle topic and frame names, {i} = vehicle number
    laser_topic: vehicle_{i}/laser
    odom_topic: vehicle_{i}/odom
    imu_frame: vehicle_{i}/imu_link
    laser_frame: vehicle_{i}/laser_link
    odom_frame: route
    base_frame: vehicle_{i}/base_link
    qos: auto                     # auto (reliable; best effort where a driver offers only that) | reliable | sensor_data
    signing_key: ""               # key file to sign every pass with (the estimator's signing_key); "" = unsigned
    use_sim_time: true            # follow /clock from the simulator or bag_replay

/**/estimator:
  ros__parameters:
    # method, fixed_point_count, dummy_ends, pairing, threshold and every other estimator setting: config/estimation.yaml,
    # one block shared with the sync node
    baseline: sine                # sine, or a baseline JSON file (e.g. from 'bridge-monitor baseline build')
    bridge_id: bridge             # bridge id of passes that name none (the route's only bridge)
    history: ""                   # SQLite history database of every assessment record; "" = none (docs/history.md)
    route: ""                     # route file: each pass against its bridge's baseline (then baseline: sine)
    alarm_window: 10              # passes per bridge the multi-pass alarm decides over (2..1000)
    signing_key: ""               # key file to sign records and alarms with; set, only passes signed by it (or by
                                  # one of pass_keys, a string array) are assessed (docs/security.md); "" = unsigned
    use_sim_time: true
