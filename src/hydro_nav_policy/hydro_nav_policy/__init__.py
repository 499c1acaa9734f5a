"""Hydrodynamics Regularization for Stable-Baselines3 and the crowd-navigation policy."""

from gymnasium.envs.registration import register

register(id='HydroCrowdNav-v0', entry_point='hydro_nav_policy.env:HydroCrowdNavEnv')
