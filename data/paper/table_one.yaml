# Table I of Lai, Pan, Yu, Yang, "Hydrodynamics Regularization in Reinforcement Learning for
# Navigating Crowded Scenarios": the test set's success rate of each algorithm with
# Hydrodynamics Regularization (sr) and the change HR brought over the same algorithm
# without it (change, the paper's "( )" values), per test environment, as fractions.
# Keys are scripts/train.py's algorithm names. Read by scripts/make_tables.py for the
# "beside the paper" table; these are the paper's numbers, not ours.
dqn:           {env2: {sr: 0.42, change: 0.07}, env3: {sr: 0.55, change: 0.01}}
ppo:           {env2: {sr: 0.36, change: 0.01}, env3: {sr: 0.56, change: 0.05}}
sac:           {env2: {sr: 0.48, change: 0.07}, env3: {sr: 0.57, change: 0.07}}
a2c:           {env2: {sr: 0.44, change: 0.01}, env3: {sr: 0.55, change: 0.09}}
ddpg:          {env2: {sr: 0.59, change: 0.08}, env3: {sr: 0.52, change: 0.05}}
td3:           {env2: {sr: 0.58, change: 0.09}, env3: {sr: 0.54, change: 0.09}}
qrdqn:         {env2: {sr: 0.52, change: 0.09}, env3: {sr: 0.55, change: 0.08}}
trpo:          {env2: {sr: 0.33, change: 0.09}, env3: {sr: 0.62, change: 0.10}}
tqc:           {env2: {sr: 0.34, change: 0.04}, env3: {sr: 0.53, change: 0.01}}
recurrent_ppo: {env2: {sr: 0.45, change: 0.05}, env3: {sr: 0.65, change: 0.04}}
maskable_ppo:  {env2: {sr: 0.60, change: 0.05}, env3: {sr: 0.56, change: 0.07}}
