# The humanoid agent: command limits, acceleration limits, body box and gait.
# Loaded by hydro_crowd_sim.core.agent.RobotParams.load(); every key is required, a value
# outside its range fails at load naming the key. Commands are body frame (REP-103).

max_forward_speed: 1.5    # m/s, v_forward upper limit          [0.1, 5]
max_backward_speed: 0.5   # m/s, v_forward lower limit (negated) [0, 5]
max_lateral_speed: 0.5    # m/s, |v_lateral| limit               [0, 5]
max_yaw_rate: 1.5         # rad/s, |yaw_rate| limit              [0.1, 10]
max_forward_accel: 1.5    # m/s^2, body x                        [0.1, 20]
max_lateral_accel: 1.0    # m/s^2, body y                        [0.1, 20]
max_yaw_accel: 4.0        # rad/s^2                              [0.1, 50]

# body box at rest (b_x depth, b_y width, b_z height), m
rest_depth: 0.3           # [0.05, 2]
rest_width: 0.5           # [0.05, 2]
rest_height: 1.6          # [0.1, 3]

# gait: the box changes with stride and twist like a pedestrian's (core/posture.py)
stride_length: 1.2        # m per gait cycle                     [0.2, 3]
stride_depth_gain: 0.3    # b_x growth at full stride            [0, 2]
shoulder_narrow: 0.1      # b_y shrink when walking sideways     [0, 0.9]
gait_bob: 0.03            # b_z dip at full stride               [0, 0.3]
reference_speed: 1.2      # m/s at which the stride is full      [0.1, 5]
