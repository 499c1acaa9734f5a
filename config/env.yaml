# HydroCrowdNav-v0 (hydro_nav_policy.env.EnvConfig.load()); a bad key or value fails at
# start-up naming it. The training set is the paper's: Environment 1 x 5 paths x 4 densities.
scenario_set: train          # a named set of hydro_nav_policy/splits.py, or null to use:
env: 1                       #   1, 2, 3, 'open' or an ETH/UCY file
path_type: SI                #   SI, USI, RAB, LANE, EOA, circle, square, ethucy
density: 1.0                 #   rho per m^2 (open space: pedestrian count)  [0, 1000]
per_cell: null               # first k scenarios of each cell of the set       [1, 100]
action_space: discrete       # discrete (grid, action masks) or continuous
mode: free                   # pedestrians deformable (free) or rigid
react_to_agent: true
dt: 0.1                      # s                                               [0.001, 1]
control_period: 0.3          # s, one decision: an integer multiple of dt      [dt, 2]
                             #   (the simulator sub-steps at dt; chosen by measurement:
                             #   results/control_period/)
perception_range: 8.0        # m                                               [0.5, 100]
mask_horizon: 0.5            # s, look-ahead of the discrete action mask  [control_period, 10]
mask_margin: 0.05            # m the robot's box keeps from the BEV's lethal pixels  [0, 1]
                             #   (chosen on val: results/eval/val_mask_margin/)
lookahead: 3.0               # m along the plan to the observation's sub-goal  [0.5, 20]
obs_pedestrians: 6           # k nearest perceived pedestrians observed, 0 off [0, 32]
obs_vehicles: 4              # k nearest perceived vehicles observed, 0 off    [0, 32]
obs_scan_rays: 32            # rays of the BEV range scan observed, 0 off     [0, 360]
progress_window: 0.0         # s: progress along the plan over this window observed  [0, 60]
                             #   (0 off; 5.0 = the local planner's patience, the memory
                             #   its decisions use: train a cloned policy with 5.0)
vehicle_horizon: 2.0         # s, look-ahead of the vehicle action mask        [0, 10]
vehicle_range: 30.0         # m, vehicles observed and masked against (10 m/s: 3 s) [0.5, 100]
vehicle_margin: 0.3          # m, vehicles grown by it in the action mask      [0, 5]
record_trace: false
reward:                      # hydro_crowd_sim/core/reward.py
  profile: default           # paper (Eq. 2 exactly) or default (never prefers a crash)
  alpha: -0.1                # speed penalty (default: per second)            [-100, 0]
  v_star: 1.0                # m/s, desired speed                              (0, 10]
  speed_tolerance: 0.2       # m/s without speed penalty around v*             [0, 10]
  progress_weight: null      # per m along the route; null: paper 0, default 1 [0, 100]
  margin: 1.0                # default profile's terminal margin               (0, 1000]
