# The sampling-based local planner (hydro_nav_policy.local_planner.PlannerConfig.load()):
# the baseline `evaluate.py --baseline local_planner` and policy_node's `controller:=planner`.
# Every key is required; an unknown key or a value outside its range fails at start-up.
horizon: 2.0              # s, rollout length                                   [0.2, 10]
steps: 10                 # rollout steps over the horizon                      [1, 100]
n_forward: 7              # command grid over the limits (plus 0 and the last)  [1, 41]
n_lateral: 5              #                                                     [1, 41]
n_yaw: 9                  #                                                     [1, 41]
forward_accel: 1.5        # m/s^2, the robot model (robot.yaml's humanoid)       [0.1, 20]
lateral_accel: 1.0        # m/s^2                                               [0.1, 20]
yaw_accel: 4.0            # rad/s^2                                             [0.1, 50]
robot_radius: 0.3         # m, the robot as a disc against people and vehicles  [0.05, 2]
                          #   (against the static map: its box, robot.yaml)
pedestrian_margin: 0.05   # m, clearance a safe rollout keeps to a person       [0, 2]
pedestrian_horizon: 1.0   # s, a contact with a person vetoes a rollout only    [0, 10]
                          #   this soon (later: a cost; people react)
vehicle_margin: 0.5       # m, ... to a vehicle                                 [0, 5]
vehicle_horizon: 4.0      # s, vehicles checked this long, the robot held at a   [0.2, 20]
                          #   rollout's end after the horizon (gap acceptance)
static_margin: 0.06       # m, ... from the robot's box outline to the BEV's     [0, 2]
                          #   lethal pixels (their edges, read between centres)
static_horizon: 1.0       # s, a static contact vetoes a rollout only this soon; [0.1, 10]
                          #   a later one cuts it short (scored from before it)
comfort_distance: 0.6     # m, clearance below which the cost grows             [0, 5]
perception_range: 6.0     # m, pedestrians farther away are ignored             [0.5, 100]
vehicle_range: 30.0       # m, vehicles farther away are ignored                [0.5, 200]
lookahead: 3.0            # m along the plan to the sub-goal (~ reach)          [0.1, 20]
plan_goal_tolerance: 1.0  # m, a plan ending farther from the goal is stale     [0, 100]
max_frame_gap: 0.5        # s, an older previous frame gives no velocities      [0.01, 10]
w_progress: 1.0           # cost weights                                        [0, 100]
w_heading: 0.3
w_clearance: 1.0
w_static: 0.5
w_smooth: 0.1             #   change from the previous command
w_lateral: 0.3            #   |v_lateral|: face the way, sidestep to avoid
patience: 5.0             # s: under patience_progress m along the plan in this  [0.5, 100]
patience_progress: 0.5    # m   long, the robot is stuck (a packed gap)           [0, 10]
stuck_comfort_scale: 0.25 # w_clearance, w_static x this while stuck (it pushes   [0, 1]
                          #   through; the safety margins stay)
