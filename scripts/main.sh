#!/usr/bin/env bash
# The main job: set up if needed, then run the ROS 2 stack with the shipped default policy on
# a test scenario (Environment 2, signalized intersection, crowd density 1.5 per m^2): the
# simulator in lockstep, the policy node and the bag recorder, each a real process started by
# scripts/launch_stack.py. The recorded bag is then evaluated offline (no rclpy) with the same
# metric code as scripts/evaluate.py: SR, AR, TS and a trajectory PNG.
#   EPISODES (default 5), SEED (default 1000), WORLD / PATH_TYPE / DENSITY override the scenario.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# shellcheck disable=SC1091
. scripts/env.sh
model="$HYDRO_ROOT/models/default_policy/model.zip"
echo "[main] run folder: $HYDRO_RUN_DIR (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
echo "[main] policy: $model (trained by scripts/train.py; its config: ${model%.zip}.json)"
period=$(python -c 'import sys; from hydro_nav_policy.deployed_policy import control_period_of
print(control_period_of(sys.argv[1]))' "$model")
echo "[main] control period: $period s (the model's; the simulator sub-steps at dt)"
python scripts/launch_stack.py config/launch/main_job.yaml --until sim \
  --set "model=$model" --set "env=${WORLD:-2}" --set "path_type=${PATH_TYPE:-SI}" \
  --set "density=${DENSITY:-1.5}" --set "seed=${SEED:-1000}" --set "episodes=${EPISODES:-5}" \
  --set "control_period=$period"
python scripts/evaluate_bag.py "$HYDRO_RUN_DIR/bag" --out "$HYDRO_RUN_DIR/evaluation.json"
