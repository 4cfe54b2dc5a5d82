#!/usr/bin/env bash
# The test suite, in the bootstrapped environment. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source scripts/env.sh
# UDP only for nodes outside LOCALHOST discovery; the nodes of tests/ros_helpers.py (LOCALHOST) run on
# rmw_fastrtps's own transports whatever this says, the stack of tests/test_fault_trial.py on the shipped
# profile (docs/ros.md, "DDS transports")
export FASTDDS_BUILTIN_TRANSPORTS="${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}"
exec python -m pytest -p no:dash -p no:cacheprovider -q -ra tests "$@"
