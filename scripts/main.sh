#!/usr/bin/env bash
# The main job. Sets up if needed, then runs what the stack has today, for real:
# the topic contract end to end (synthetic publisher -> bag recorder + contract checker, all
# real ROS 2 processes started by scripts/launch_stack.py), then reads the recorded bag back
# without rclpy and checks every message against the contract.
# The simulator, the policy and the evaluation of a navigation episode are not built yet
# (issues 3-7): when they land, this job runs them instead.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# shellcheck disable=SC1091
. scripts/env.sh
echo "[main] run folder: $HYDRO_RUN_DIR (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
python scripts/launch_stack.py config/launch/contract_demo.yaml --set seed=0 --until check
python scripts/inspect_bag.py "$HYDRO_RUN_DIR/bag"
echo "[main] NOTE: navigation (simulator + policy + SR/AR/TS evaluation) is not built yet;"
echo "[main]       this run checked the ROS 2 topic contract and bag recording only."
