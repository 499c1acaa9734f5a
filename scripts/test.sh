#!/usr/bin/env bash
# The test command: set up if needed, then ruff, the integration tests (test/) and every
# package's unit tests through `colcon test`, then one summary line over all of them.
# Exits non-zero if anything fails, or if any test suite collected no test.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# shellcheck disable=SC1091
. scripts/env.sh
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
results="$HYDRO_RUN_DIR/test-results"
mkdir -p "$results"
status=0

echo "[test] ruff check"
ruff check . || status=1

echo "[test] pytest test/ (integration: real nodes; two workers, each on a ROS domain of its own)"
# real processes, each test run once (no reruns): tests check exit codes, JSON lines, topics
# and bags, with generous deadlines for waiting and no wall-clock threshold. Two xdist
# workers (HYDRO_TEST_WORKERS): the tests wait on discovery and process start-ups, so two
# share the two cores
python -m pytest test -n "${HYDRO_TEST_WORKERS:-2}" --junit-xml="$results/integration.xml" -q \
  --durations=10 || status=1

echo "[test] colcon test (unit tests of each package, two xdist workers each)"
# colcon runs the packages in dependency order, one at a time: the workers share the cores
rm -rf build/*/pytest.xml
colcon --log-base "$HYDRO_RUN_DIR/colcon_log" test --base-paths src \
  --return-code-on-test-failure --parallel-workers 2 --pytest-args -n "${HYDRO_TEST_WORKERS:-2}" \
  --event-handlers console_cohesion+ summary+ || status=1

python scripts/test_summary.py "$results/integration.xml" build/*/pytest.xml || status=1
exit "$status"
