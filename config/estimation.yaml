# The estimator's settings: ONE block for the estimator node AND the sync node (docs/ros.md, "Estimation
# parameters"). The sync node cuts each vehicle's window where the estimator crops and fits
# (integration_margin_m, knot_spacing_s, position_method, position_tail_s), so both must get the same values: give this file to both.
#   ros2 run bridge_monitor sync      --ros-args --params-file config/bridge_monitor.yaml --params-file config/estimation.yaml
#   ros2 run bridge_monitor estimator --ros-args --params-file config/bridge_monitor.yaml --params-file config/estimation.yaml
# The launch file passes it to both. Offline, 'bridge-monitor assess --estimation-file config/estimation.yaml'
# reads the same file, so live and offline estimate alike. "/**" is right here because only these two nodes get
# the file (the simulator and the dashboard would refuse these names). Generated from the schema in
# bridge_monitor/estimation/config.py, whose defaults these are; test/ros/test_estimation_params.py keeps them equal.
/**:
  ros__parameters:
    gravity: 9.80665              # gravity removed from the specific force (Step 1) [m/s^2], (0, 100]
    integration_margin_m: 1.0     # crop beyond each bridge end [m], [0, 100]; the sync node's margin must be >= it
    fixed_point_count: 0          # 0 = vehicle count - 1 (quarter points for 4 vehicles); else 1..63 (was fixed_points)
    dummy_ends: true              # supports as dummy fixed points with zero mode shape
    pairing: index                # index | best (pair modes by best MAC, for 5 or 6 vehicles)
    drift_model: vehicle_clocks   # Step 2 drift removal (Eq. 7): vehicle_clocks | leader_line
    drift_velocity_limit: 0.0     # vehicle_clocks: largest fitted follower velocity error [m/s]; 0 = automatic (field 2, else off)
    threshold: 0.985              # mean MAC below this: state "deviates" (a learned baseline brings its own)
    knot_spacing_s: 0.1           # knot spacing of the position fit to the tire counts [s], (0, 60]
    position_method: auto         # position fit: auto | lsq | feasible (set-membership)
    position_tail_s: 0.5          # samples after the crop for the set-membership fit [s]; 0 = none (MAC 0.5 s sooner)
    position_solver: full         # set-membership LP: full | active_set | warm (less CPU; docs/estimation.md)
    vehicle_spacing_m: 0.0        # convoy spacing d [m]: each pass's clock offsets checked (docs/vehicles.md, Clocks); 0 = unknown, no check
    min_window_samples: 20        # fewest samples in the window t_a..t_b, >= 3
    method: paper                 # paper | robust (band-passed Step 2, smooth Step 3) | field (robust + per-vehicle distance scale)
    laser_min_range: 0.0          # laser ranges below this are missing samples [m]
    laser_max_range: 5.0          # laser ranges above this are missing samples [m]
    accel_range: 39.2266          # accelerometer full scale [m/s^2] (4 g): samples with |f| >= it are missing; .inf = off
    max_gap_s: 0.0025             # longest run of missing samples that is interpolated [s]
    # each method's own settings: namespaced parameters <method>.<key> (-p robust.smoothing:=0.01), here nested maps;
    # a setting of a method other than 'method' must stay at its default (else both nodes refuse to start)
    field:
      scale_max: 0.03             # largest |distance scale error| of one vehicle, (0, 0.2] (was field_scale_max)
      max_shift: 0.1              # largest count-start shift between two vehicles [m], (0, 10] (was field_max_shift)
      frame: convoy               # convoy (convoy-mean frame) | leader (vehicle 1's counts) (was field_frame)
      drift_model: leader_line    # Eq. 7 of its final stage, in place of drift_model: leader_line | vehicle_clocks
      quantum: 0.0                # count step of the fine fit's bound [m]; 0 = automatic (0.02) (was field_quantum)
    frequency:
      stages: robust              # whose Steps 1-4 give D: robust | field (tire scales estimated per pass)
    robust:                       # the robust levers (docs/robust.md, "Settings")
      bandpass: true              # band-pass the Step 2 differences (false: the ablation)
      band_low_hz: 2.0            # band-pass lower edge [Hz], [0, 1000)
      band_high_hz: 60.0          # band-pass upper edge [Hz], (0, 1000], > band_low_hz
      filter_order: 4             # Butterworth order, 1..16
      pad_s: 1.0                  # zeros on each side before filtering [s]
      conversion: smooth          # Step 3: smooth | pointwise (the paper's N^-1) | sweep
      sine_terms: 0               # smooth conversion: sine terms; 0 = automatic (n_fix + 1)
      smoothing: 0.003            # smooth conversion: curvature penalty lambda, >= 0
      rank: 0                     # sweep fit: shapes fitted; 0 = automatic (min(n_mov - 1, n_fix))
      basis_count: 6              # sweep fit: sine terms
      curvature_penalty: 0.0      # sweep fit: curvature penalty
      window: bridge              # Step 3 samples: bridge (all moving points on [0, L]) | paper (t_a..t_b)
      decimate_hz: 250.0          # Step 3 on samples thinned to about this rate [Hz]; 0 = no thinning
      align: true                 # road-profile alignment of the followers before Step 2
