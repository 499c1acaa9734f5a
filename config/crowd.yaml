# Pedestrian dynamics: social force on oriented boxes (Helbing & Molnar 1995) and posture.
# Loaded by hydro_crowd_sim.core.crowd.CrowdParams.load(); every key is required, a value
# outside its range fails at load naming the key. Forces are accelerations (m/s^2).

# driving term (v0 e - v) / tau towards the next waypoint
relaxation_time: 0.5      # tau, s                                  [0.05, 10]
max_speed_factor: 1.3     # speed cap as a multiple of desired speed [1, 3]
waypoint_radius: 0.5      # m, a waypoint closer than this is reached [0.05, 5]

# pedestrian-pedestrian repulsion A exp(-gap / B) on the box-to-box gap
ped_strength: 7.0         # A, m/s^2 (H&M 1995: V0 / sigma = 2.1 / 0.3) [0, 1000]
ped_range: 0.3            # B, m                                      [0.01, 5]
anisotropy: 0.5           # lambda, weight of a neighbour behind      [0, 1]
evasion: 0.6              # sideways (right) share of the push from people one closes in on [0, 2]
contact_stiffness: 50.0   # 1/s^2, extra push per metre of overlap    [0, 200]
neighbor_cutoff: 2.0      # m, centre distance beyond which no force  [0.5, 10]
exact_gap_below: 1.0      # m, exact box distance below this gap      [0, 10]

# walls and obstacles
wall_strength: 20.0       # m/s^2                                     [0, 1000]
wall_range: 0.2           # m                                         [0.01, 5]
wall_cutoff: 1.5          # m, centre-to-wall distance                [0.1, 10]

# the agent, when pedestrians react to it (SimConfig.react_to_agent): people give a robot a
# wider berth than each other (about 1 m of passing distance; with A, B of a person a standing
# robot at rho 1.5 is walked into within seconds)
agent_strength: 30.0      # m/s^2                                     [0, 1000]
agent_range: 0.6          # m                                         [0.01, 5]

# posture (free mode only; the rigid mode locks yaw to heading and box to rest_box)
shoulder_turn_max: 1.3    # rad, torso turn to pass a close neighbour [0, pi/2]
shoulder_turn_gap: 0.5    # m, box gap at which the turn starts       [0, 5]
yaw_time_constant: 0.25   # s, first-order torso yaw response         [0.01, 10]
max_yaw_rate: 4.0         # rad/s                                     [0.1, 20]
heading_min_speed: 0.3    # m/s, rigid mode holds the yaw below it    [0, 2]

# gait: the box (b_x, b_y, b_z) changes with stride and twist
stride_length: 1.4        # m per gait cycle (two steps)              [0.2, 3]
stride_depth_gain: 0.3    # b_x growth at full stride                 [0, 2]
shoulder_narrow: 0.15     # b_y shrink when turned fully sideways     [0, 0.9]
gait_bob: 0.03            # b_z dip at full stride                    [0, 0.3]
reference_speed: 1.3      # m/s at which the stride is full           [0.1, 5]
