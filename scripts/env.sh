# shellcheck shell=bash
# The one environment file of hydro-nav: source it (scripts do) to get the venv, the colcon
# workspace and an isolated, local-only ROS 2 graph.
#   HYDRO_RUN_DIR   folder for this run's logs (default: runs/<timestamp>)
#   ROS_DOMAIN_ID   kept if set; otherwise derived from the shell's PID (0..101)
#   HYDRO_DDS_NETWORK=1  DDS on every network interface (default: loopback only)
HYDRO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export HYDRO_ROOT
if [ ! -x "$HYDRO_ROOT/.venv/bin/python" ] || [ ! -f "$HYDRO_ROOT/install/setup.bash" ]; then
  echo "hydro-nav: not set up yet; run scripts/setup.sh first" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
. "$HYDRO_ROOT/.venv/bin/activate"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
# install/setup.bash must come after AMENT_PREFIX_PATH: it prepends the workspace to it.
_hydro_nounset=0; case $- in *u*) _hydro_nounset=1; set +u;; esac
# shellcheck disable=SC1091
. "$HYDRO_ROOT/install/setup.bash"
[ "$_hydro_nounset" = 1 ] && set -u; unset _hydro_nounset
# There is no `ros2 run` here: put each package's executables (install/<pkg>/lib/<pkg>) on PATH.
for _hydro_lib in "$HYDRO_ROOT"/install/*/lib/*/; do
  case ":$PATH:" in *":${_hydro_lib%/}:"*) ;; *) PATH="${_hydro_lib%/}:$PATH";; esac
done
unset _hydro_lib
export PATH
export HYDRO_RUN_DIR="${HYDRO_RUN_DIR:-$HYDRO_ROOT/runs/$(date +%Y%m%d-%H%M%S)-$$}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$HYDRO_RUN_DIR/ros_log}"
mkdir -p "$ROS_LOG_DIR"
# DDS on this machine only: config/dds/loopback.xml binds Fast DDS to 127.0.0.1 (UDPv4,
# multicast discovery on loopback) and shared memory. (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# alone still binds 0.0.0.0 and every interface's address.) HYDRO_DDS_NETWORK=1 leaves Fast
# DDS's defaults, for a robot whose nodes span machines.
if [ "${HYDRO_DDS_NETWORK:-0}" = 1 ]; then
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-SUBNET}"
else
  export FASTRTPS_DEFAULT_PROFILES_FILE="$HYDRO_ROOT/config/dds/loopback.xml"
  export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
fi
# A ROS domain no other hydro-nav run on this machine holds: lock files in /tmp, the lock
# (fd 9) held as long as this shell and its children live. Set ROS_DOMAIN_ID to choose one.
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  mkdir -p /tmp/hydro-nav-domains
  for _hydro_try in $(seq 0 101); do
    _hydro_id=$(( (_hydro_try + $$) % 101 + 1 ))
    exec 9>"/tmp/hydro-nav-domains/$_hydro_id.lock"
    if flock -n 9; then export ROS_DOMAIN_ID=$_hydro_id; break; fi
  done
  unset _hydro_try _hydro_id
fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export PYTHONUNBUFFERED=1
