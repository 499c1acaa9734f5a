# Table II of Lai, Pan, Yu, Yang, "Hydrodynamics Regularization in Reinforcement Learning for
# Navigating Crowded Scenarios": MaskablePPO's success rate per crowd density on the training
# set (Environment 1) and the test set (Environments 2 and 3) with one term of Hydrodynamics
# Regularization switched off (without: trans, deform, rotate or posture; null: every term on),
# as fractions. Read by scripts/make_tables.py for Table II; these are the paper's numbers,
# not ours.
densities: [0.0, 0.5, 1.0, 1.5, 2.0]
rows:
  - {without: trans,   train: [0.87, 0.75, 0.76, 0.65, 0.60], test: [0.58, 0.55, 0.47, 0.43, 0.38]}
  - {without: deform,  train: [0.93, 0.88, 0.83, 0.78, 0.69], test: [0.71, 0.63, 0.61, 0.56, 0.43]}
  - {without: rotate,  train: [0.90, 0.81, 0.82, 0.71, 0.68], test: [0.70, 0.60, 0.58, 0.49, 0.42]}
  - {without: posture, train: [0.93, 0.87, 0.82, 0.70, 0.62], test: [0.71, 0.62, 0.60, 0.47, 0.40]}
  - {without: null,    train: [0.93, 0.88, 0.83, 0.78, 0.70], test: [0.71, 0.63, 0.61, 0.58, 0.44]}
