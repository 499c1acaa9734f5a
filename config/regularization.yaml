# Hydrodynamics Regularization (paper Sec. III-B/III-C), loaded by
# hydro_nav_policy.regularization.load_regularization_yaml into frozen, validated dataclasses.
regularization:
  enabled: true              # false: every algorithm trains exactly as upstream
  speed_weight: 1.0          # [0, 1000], weight of L_speed (Eq. 12)
  use_trans: true            # Table II ablation switches: terms of v_hat (Eq. 10)
  use_deform: true
  use_rotate: true
  use_posture: true          # L_posture (Eq. 13) on/off
  gamma: 0.1                 # [0, 1000], gamma of Eq. 13
  posture_mode: abs          # abs: |sum_i w_i o_a x o_i|; squared: (sum)^2; sum_abs: sum_i w_i |.|
  posture_weights: inverse_distance  # inverse_distance (w_i = 1/d_i, Eq. 13) or centrality (c_i/d_i)
  strategy: agent            # fluid element: agent (literal Eq. 10) or crowd (SPH flow field)
  rotate_sign: cross         # cross: true omega x dr; paper: Eq. 10 as printed
  smoothing_length: 2.0      # [0.001, 100] m, SPH kernel support of the crowd strategy
  k_pedestrians: 8           # [1, 256], pedestrians carried in the "hydro" observation key
  softmax_temperature: 1.0   # [0.001, 1000], tau of softmax(Q / tau) for DQN / QR-DQN
# The one mapping from SB3 actions to the commanded body-frame velocity (actions.ActionMap).
actions:
  v_forward: [-0.5, 1.5]     # m/s (low, high)
  v_lateral: [-0.5, 0.5]     # m/s
  yaw_rate: [-1.0, 1.0]      # rad/s
  n_forward: 5               # discrete grid n_forward x n_lateral x n_yaw, each in [1, 101]
  n_lateral: 3
  n_yaw: 5
