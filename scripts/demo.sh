#!/usr/bin/env bash
# The main job on its embedded defaults: bridge, perception and policy as three processes, a goal
# 5 m away, every topic recorded to a rosbag2 bag, a summary, a video and a frame strip, and a
# non-zero exit if the goal was not reached. Outputs land in outputs/demo/. Extra arguments go to
# scripts/demo.py (e.g. --lowlevel DIR --student DIR --timeout 90).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source scripts/env.sh
# Fast DDS transports of every process of the demo (scripts/demo.py's stack_env): the shipped profile,
# shared memory with an 8 MiB segment + UDPv4 (docs/ros.md, "DDS transports")
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$ROOT/install/anymal_prior_sim/share/anymal_prior_sim/config/fastdds.xml}"
rm -rf outputs/demo
exec python scripts/demo.py --out outputs/demo "$@"
