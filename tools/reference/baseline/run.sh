#!/usr/bin/env bash
# Lockstep throughput of this checkout beside an earlier commit's, measured alternately in
# the same run, so that a speed-up is a ratio on one host rather than two figures from two
# days (this shared host's speed differs by 10-20 % from day to day).
#
#   tools/reference/baseline/run.sh [COMMIT]     # default 1027222: issue 11's filing
#
# Builds COMMIT's rac-bench, rac-plant and rac-controller in a git worktree under
# target/baseline/COMMIT (minutes, once; cached), and this checkout's release binaries
# (`cargo build --release`), then alternates `rac-bench throughput --json` of the two,
# ROUNDS (3) times, each bench with its own defaults (placements, spin) run from its own
# tree (its own scenario files), and prints every placement's median with its range and
# the ratios compare.py derives. Environment: ROUNDS, DURATION (100 simulated s).
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
COMMIT="$(git -C "$ROOT" rev-parse --short "${1:-1027222}")"
BASE="$TARGET/baseline/$COMMIT"
ROUNDS="${ROUNDS:-3}"
DURATION="${DURATION:-100}"

if [ ! -x "$BASE/target/release/rac-bench" ]; then
  if [ ! -d "$BASE/tree" ]; then
    git -C "$ROOT" worktree add --detach "$BASE/tree" "$COMMIT" >&2
  fi
  (cd "$BASE/tree" && CARGO_TARGET_DIR="$BASE/target" cargo build --release --locked --bins \
    -p tools -p plant -p controller >&2)
fi
(cd "$ROOT" && cargo build --release --locked --bins -p tools -p plant -p controller >&2)

exec python3 "$HERE/compare.py" --rounds "$ROUNDS" --duration "$DURATION" \
  "baseline $COMMIT" "$BASE/target/release/rac-bench" "$BASE/tree" \
  "this checkout" "$TARGET/release/rac-bench" "$ROOT"
