# Source me: activates the project venv as an ament prefix and overlays the colcon install space.
# Safe under `set -u` (colcon's setup.bash is not, so it is sourced with -u switched off).
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_venv="${VENV:-$_root/.venv}"
export VIRTUAL_ENV="$_venv"
export PATH="$_venv/bin:$PATH"
export AMENT_PREFIX_PATH="$_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYTHONPATH="$_root/training${PYTHONPATH:+:$PYTHONPATH}"
export ANYMAL_PRIOR_ARTIFACTS="${ANYMAL_PRIOR_ARTIFACTS:-$_root/training/artifacts}"  # the policy node's default exports
if [ -f "$_root/install/setup.bash" ]; then
  _u=$(set +o | grep nounset); set +u
  # shellcheck disable=SC1091
  COLCON_TRACE="" source "$_root/install/setup.bash"
  eval "$_u"
fi
unset _root _venv _u
