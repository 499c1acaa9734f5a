"""Hydrodynamics Regularization for Stable-Baselines3 and the crowd-navigation policy."""
