#!/usr/bin/env bash
# The main job on its embedded defaults. Until a trained policy ships, this runs the simulation
# bridge on the default course for a few seconds, records a rosbag2 bag of every topic, renders a
# picture, and prints what the bag holds. Outputs land in outputs/demo/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source scripts/env.sh
OUT="$ROOT/outputs/demo"
rm -rf "$OUT" && mkdir -p "$OUT"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((1 + $$ % 100))}" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
SECONDS_SIM="${DEMO_SECONDS:-5}"
run() { "$(python -c "from ament_index_python.packages import get_package_prefix as p; print(p('$1'))")/lib/$1/$2" "${@:3}"; }

echo "[demo] recording to $OUT/bag (domain $ROS_DOMAIN_ID)"
run anymal_prior_sim record_bag "$OUT/bag" --until-gone --discovery-timeout 30 &
rec=$!
run anymal_prior_sim bridge --ros-args -p duration_s:="$SECONDS_SIM" -p mode:=realtime
wait "$rec"
run anymal_prior_sim render --terrain mixed --difficulty 0.5 --seconds 1 --png "$OUT/robot.png"
run anymal_prior_sim render --terrain mixed --difficulty 0.5 --seconds 0.2 --overview --png "$OUT/course.png"
python - "$OUT/bag" <<'PY'
import sys
from rosbags.rosbag2 import Reader
with Reader(sys.argv[1]) as r:
    print(f"[demo] bag {sys.argv[1]}: {r.message_count} messages over {r.duration * 1e-9:.2f} s")
    for c in sorted(r.connections, key=lambda c: c.topic):
        print(f"  {c.topic:18s} {c.msgtype:34s} {c.msgcount}")
PY
echo "[demo] pictures: $OUT/robot.png $OUT/course.png"
