# scripts/train.py: RL-Zoo-style hyperparameters per algorithm. A key that does not exist
# fails at start-up. `action_space` picks the env's continuous or discrete action space;
# `policy` the SB3 policy class; `hyperparams` go to the algorithm's constructor.
env: config/env.yaml                     # HydroCrowdNav-v0 config (training set)
regularization: config/regularization.yaml
n_envs: 2                                # parallel environments               [1, 64]
vec_env: subproc                         # subproc (one process each) or dummy
checkpoint_every: 20000                  # env steps between checkpoints       [100, 1e9]
keep_checkpoints: 0                      # newest checkpoints kept in a series [0, 10000]
algorithms:
  maskable_ppo:
    action_space: discrete
    policy: MultiInputPolicy
    hyperparams: {n_steps: 1024, batch_size: 128, n_epochs: 10, learning_rate: 3.0e-4,
                  gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.01,
                  policy_kwargs: {net_arch: [128, 128]}}
  ppo:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {n_steps: 1024, batch_size: 128, n_epochs: 10, learning_rate: 3.0e-4,
                  gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0,
                  policy_kwargs: {net_arch: [128, 128]}}
  recurrent_ppo:
    action_space: continuous
    policy: MultiInputLstmPolicy
    hyperparams: {n_steps: 512, batch_size: 128, n_epochs: 10, learning_rate: 3.0e-4,
                  gamma: 0.99, gae_lambda: 0.95,
                  policy_kwargs: {net_arch: [128], lstm_hidden_size: 128}}
  a2c:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {n_steps: 8, learning_rate: 7.0e-4, gamma: 0.99, ent_coef: 0.0,
                  policy_kwargs: {net_arch: [128, 128]}}
  trpo:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {n_steps: 1024, batch_size: 128, learning_rate: 1.0e-3, gamma: 0.99,
                  policy_kwargs: {net_arch: [128, 128]}}
  dqn:
    action_space: discrete
    policy: MultiInputPolicy
    hyperparams: {learning_rate: 1.0e-4, buffer_size: 100000, learning_starts: 1000,
                  batch_size: 64, train_freq: 4, gradient_steps: 1,
                  target_update_interval: 1000, exploration_fraction: 0.2,
                  exploration_final_eps: 0.05, policy_kwargs: {net_arch: [256, 256]}}
  qrdqn:
    action_space: discrete
    policy: MultiInputPolicy
    hyperparams: {learning_rate: 1.0e-4, buffer_size: 100000, learning_starts: 1000,
                  batch_size: 64, train_freq: 4, target_update_interval: 1000,
                  exploration_fraction: 0.2, policy_kwargs: {net_arch: [256, 256]}}
  sac:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {learning_rate: 3.0e-4, buffer_size: 100000, learning_starts: 1000,
                  batch_size: 256, train_freq: 1, gradient_steps: 1,
                  policy_kwargs: {net_arch: [256, 256]}}
  tqc:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {learning_rate: 3.0e-4, buffer_size: 100000, learning_starts: 1000,
                  batch_size: 256, policy_kwargs: {net_arch: [256, 256]}}
  td3:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {learning_rate: 1.0e-3, buffer_size: 100000, learning_starts: 1000,
                  batch_size: 256, policy_kwargs: {net_arch: [256, 256]}}
  ddpg:
    action_space: continuous
    policy: MultiInputPolicy
    hyperparams: {learning_rate: 1.0e-3, buffer_size: 100000, learning_starts: 1000,
                  batch_size: 256, policy_kwargs: {net_arch: [256, 256]}}
