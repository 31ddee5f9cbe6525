# Sourced by ./myoe (and by hand: `source scripts/env.sh`): the environment every MYOE-ROS
# process runs in. It activates the venv, overlays the colcon install/ of this workspace,
# keeps DDS discovery on this host, and selects headless rendering.
_myoe_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export MYOE_ROOT="$_myoe_root"
export VIRTUAL_ENV="$_myoe_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# ament_index lookups of the wheels' packages (std_msgs, sensor_msgs, ...) start at the venv.
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
_myoe_nounset=0; case $- in *u*) _myoe_nounset=1; set +u;; esac
# shellcheck disable=SC1091
[ -f "$_myoe_root/install/local_setup.bash" ] && source "$_myoe_root/install/local_setup.bash"
[ "$_myoe_nounset" = 1 ] && set -u
unset _myoe_nounset _myoe_root
# DDS: never multicast off this host; a test session picks its own ROS_DOMAIN_ID.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-$MUJOCO_GL}"
export PYTHONUNBUFFERED=1
