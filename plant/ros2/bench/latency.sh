#!/usr/bin/env bash
# The ROS 2 path measured: the paper scenario through the fake ros2_control arm
# (plant/ros2/tests/fake_arm.py: MuJoCo + Cyclone DDS, joint states at 500 Hz) and
# rac-ros2-bridge with the unchanged rac-controller --timing plant, then the same controller
# on the project's own plant (rac-plant, joint states at the same 500 Hz) for comparison.
# Prints, from the same run:
#   - joint_states in -> effort out through the bridge (DDS take -> DDS publish, each torque
#     paired with the state it answers), and its stages;
#   - the controller's state -> torque on iceoryx2 (its part of that);
#   - the fake arm's own view: joint state published -> next effort received, both ends on
#     Cyclone DDS (pairs an effort with the newest state before it, so a late answer is
#     counted against the next state: a lower bound when answers are late);
#   - tracking (t in (2, T] s) through ROS 2 and on rac-plant.
#
#   plant/ros2/bench/latency.sh [SECONDS]      (root: it makes a network namespace)
#
# Needs the release binaries (cargo build --release -p ros2-bridge -p controller -p plant)
# and tools/setup's Python (cyclonedds, mujoco). Discovery stays in the namespace.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../../.." && pwd)"
cd "$ROOT"
DURATION="${1:-20}"
BIN="$ROOT/target/release"
PY="$ROOT/target/ext/venv/bin/python"
NS="rac-ros2-bench-$$"
OUT="$(mktemp -d)"
SCENARIO=configs/scenarios/paper.toml
Q0="-0.3321068405771921,-0.7317088358213424,-0.5357427901689807,1.1297768502776073,0.29107285450125725,1.0684176187621908,-1.6455778902040776"
JOINTS="right_s0,right_s1,right_e0,right_e1,right_w0,right_w1,right_w2"
PIDS=()

for b in rac-ros2-bridge rac-controller rac-plant; do
  [ -x "$BIN/$b" ] || { echo "latency.sh: $BIN/$b missing: cargo build --release -p ros2-bridge -p controller -p plant" >&2; exit 2; }
done
"$PY" -c 'import cyclonedds, mujoco' 2>/dev/null || { echo "latency.sh: run tools/setup (cyclonedds, mujoco)" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "latency.sh: needs root for its network namespace" >&2; exit 2; }

cleanup() {
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${PIDS[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  ip netns delete "$NS" 2>/dev/null || true
}
trap cleanup EXIT
ip netns add "$NS"
ip netns exec "$NS" ip link set lo up
ip netns exec "$NS" ip link set lo multicast on
ip netns exec "$NS" ip route add 224.0.0.0/4 dev lo
# `exec`: the background job's pid is the program's, so that it can be signalled.
inns() { exec ip netns exec "$NS" "$@"; }

cat > "$OUT/bridge.toml" <<EOF
sensor_rate_hz = 500.0
rate_tolerance = 0.5
gravity = "controller"
command_timeout_periods = 20
state_timeout_s = 0.1
[safe]
behaviour = "damp"
EOF

echo "== the paper scenario through ROS 2 ($DURATION s of control), under the machine's load ($(cut -d' ' -f1-3 /proc/loadavg))"
(inns "$PY" -u plant/ros2/tests/fake_arm.py --urdf configs/robots/baxter/baxter.urdf \
  --joints "$JOINTS" --q0="$Q0" > "$OUT/fake.json" 2> "$OUT/fake.log") &
PIDS+=($!); FAKE=$!
(RUST_LOG=warn inns "$BIN/rac-ros2-bridge" --scenario "$SCENARIO" --config "$OUT/bridge.toml" \
  --prefix rac/bench/ros2 --summary-json > "$OUT/bridge.json" 2> "$OUT/bridge.log") &
PIDS+=($!); BRIDGE=$!
sleep 4
(RUST_LOG=warn inns "$BIN/rac-controller" --scenario "$SCENARIO" --timing plant --prefix rac/bench/ros2 \
  --max-state-age-periods 50 --duration "$DURATION" --summary-json > "$OUT/ctl_ros2.json" 2> "$OUT/ctl_ros2.log") \
  || { echo "the controller failed:"; cat "$OUT/ctl_ros2.log"; exit 1; }
kill -TERM "$BRIDGE"; wait "$BRIDGE" || true
kill -TERM "$FAKE"; wait "$FAKE" || true

echo "== the same controller on rac-plant at 500 Hz"
RUST_LOG=warn "$BIN/rac-plant" --scenario "$SCENARIO" --sensor-rate-hz 500 --command-timeout-periods 20 \
  --prefix rac/bench/plant$$ > /dev/null 2> "$OUT/plant.log" &
PIDS+=($!); PLANT=$!
sleep 1
RUST_LOG=warn "$BIN/rac-controller" --scenario "$SCENARIO" --timing plant --prefix rac/bench/plant$$ \
  --max-state-age-periods 50 --duration "$DURATION" --summary-json > "$OUT/ctl_plant.json" 2> "$OUT/ctl_plant.log" \
  || { echo "the controller failed:"; cat "$OUT/ctl_plant.log"; exit 1; }
kill -TERM "$PLANT"; wait "$PLANT" || true

python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
def last_json(name):
    lines = [l for l in open(f"{out}/{name}") if l.startswith("{")]
    return json.loads(lines[-1])
b, f = last_json("bridge.json"), last_json("fake.json")
c, p = last_json("ctl_ros2.json"), last_json("ctl_plant.json")
row = lambda name, d, k50="p50_us", k99="p99_us": print(f"  {name:<58} p50 {d[k50]:8.1f} µs   p99 {d[k99]:8.1f} µs   (n = {d.get('count', '-')})")
print("latency (measured under load):")
l = b["latency"]
row("bridge: joint_states taken -> effort published", l["ros_in_to_ros_out"])
row("  taken -> read by the plant loop", l["ros_in_to_loop"])
row("  read -> torque back over iceoryx2 (the controller's tick)", l["loop_to_write"])
row("  torque -> published on DDS", l["write_to_ros_out"])
row("controller: state -> torque (iceoryx2 path)", c["state_to_torque_us"], "p50", "p99")
row("fake arm: joint state published -> next effort received", f["latency"])
print(f"  held states (the controller answered after the next state): bridge {b['held_states']} of {b['states']}")
print("tracking, t in (2, T] s:")
for name, s in (("through ROS 2 (fake arm, MuJoCo)", c), ("rac-plant (the project's simulator)", p)):
    t = s["tracking"]
    print(f"  {name:<38} RMSE {t['rmse_pos_m']:.2e} m, {t['rmse_orient_rad']:.2e} rad; "
          f"{s['ticks']} ticks at {s['rate_hz']} Hz in {s['uptime_s']:.1f} s")
PY
echo "(files: $OUT)"
