#!/usr/bin/env bash
# The project's model beside pinocchio 4.1 (C++), measured alternately in the same run:
# `rac-bench model --json` and this directory's bench.cpp time the same quantities on the
# same chain at the same states; compare.py prints the table of ratios and writes
# target/pinocchio/compare.json.
#
#   tools/reference/pinocchio/run.sh            # from anywhere in the repository
#
# Environment: ROUNDS (5) rounds of project then pinocchio; CORE (the last CPU) both sides
# are pinned to; SCENARIO (configs/scenarios/paper.toml) gives the URDF, base and tip;
# STATES (64), BATCH (100 calls per sample), SAMPLES (1000), SEED (1) as in `rac-bench model`;
# STATISTIC (min: each round's fastest sample, or median) as in compare.py.
# First run: creates a virtual environment under target/pinocchio/venv (PyPI: pin 4.1 and
# the cmeel headers it needs) and compiles bench.cpp (minutes); both are cached, bench.cpp is
# recompiled when it or the flags change.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
OUT="$TARGET/pinocchio"
VENV="$OUT/venv"
ROUNDS="${ROUNDS:-5}"
CORE="${CORE:-$(($(nproc) - 1))}"
SCENARIO="${SCENARIO:-$ROOT/configs/scenarios/paper.toml}"
SETTINGS=(--states "${STATES:-64}" --batch "${BATCH:-100}" --samples "${SAMPLES:-1000}" --seed "${SEED:-1}")
mkdir -p "$OUT"

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV" || { echo "run.sh: 'python3 -m venv $VENV' failed (is python3-venv installed?)" >&2; exit 2; }
fi
PY="$VENV/bin/python"
P="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cmeel.prefix"
if [ ! -f "$P/include/pinocchio/config.hpp" ] || [ ! -d "$P/include/eigen3" ] \
  || [ ! -f "$P/include/urdfdom_headers/urdf_model/model.h" ]; then
  "$VENV/bin/pip" install -q "pin>=4.1,<4.2" "cmeel-eigen>=3.4.1" "cmeel-urdfdom-headers==3.0.0"
fi

# Header-only pinocchio compiled here for the baseline x86-64 ISA, as the Rust build targets
# (no target-cpu in the workspace); the URDF parser comes from the wheel's libraries.
CXX="${CXX:-g++}"
FLAGS=(-std=c++17 -O3 -DNDEBUG -march=x86-64 -mtune=generic)
DEFS=(-DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
  -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3
  -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0)
INCS=(-I"$P/include" -I"$P/include/eigen3" -I"$P/include/urdfdom_headers" -I"$P/include/urdfdom")
LIBS=(-L"$P/lib" -Wl,-rpath,"$P/lib" -lpinocchio_parsers -lpinocchio_default -lurdfdom_model
  -lboost_filesystem -lboost_serialization -ltinyxml2 -lconsole_bridge)
BIN="$OUT/bench"
STAMP="$( (cat "$HERE/bench.cpp"; "$CXX" --version | head -1; echo "${FLAGS[*]} ${DEFS[*]}") | sha256sum | cut -d' ' -f1)"
if [ ! -x "$BIN" ] || [ "$(cat "$BIN.stamp" 2>/dev/null)" != "$STAMP" ]; then
  echo "compiling bench.cpp ($CXX ${FLAGS[*]}) ..." >&2
  t0=$(date +%s.%N)
  "$CXX" "${FLAGS[@]}" "${DEFS[@]}" -Wno-deprecated-declarations "${INCS[@]}" "$HERE/bench.cpp" -o "$BIN.tmp" "${LIBS[@]}"
  mv "$BIN.tmp" "$BIN"
  echo "$STAMP" > "$BIN.stamp"
  printf '%.0f' "$(echo "$(date +%s.%N) - $t0" | bc)" > "$BIN.build_s"
  echo "compiled in $(cat "$BIN.build_s") s" >&2
  BUILD="compiled in $(cat "$BIN.build_s") s wall"
else
  BUILD="cached binary, compiled in $(cat "$BIN.build_s" 2>/dev/null || echo '?') s wall"
fi
[ "${1:-}" = "--build-only" ] && exit 0

(cd "$ROOT" && cargo build --release -q -p tools --bin rac-bench)
RAC="$TARGET/release/rac-bench"
read -r URDF BASE TIP < <("$PY" -c '
import sys, tomllib, pathlib
f = pathlib.Path(sys.argv[1])
try:
    r = tomllib.loads(f.read_text())["robot"]
    print((f.parent / r["urdf"]).resolve(), r["base"], r["tip"])
except (OSError, KeyError, tomllib.TOMLDecodeError) as e:
    sys.exit(f"{f}: expected a scenario with [robot] urdf, base and tip: {e!r}")
' "$SCENARIO")
PIN_URDF="$OUT/$(basename "$URDF" .urdf)-pinocchio.urdf"
"$PY" "$HERE/rename_joint.py" "$URDF" "$PIN_URDF"

RUST_FLAGS="$(rustc --print cfg | sed -n 's/^target_feature="\(.*\)"$/\1/p' | paste -sd, -)"
files=()
for r in $(seq 1 "$ROUNDS"); do
  echo "round $r/$ROUNDS: project ..." >&2
  "$RAC" --json model --scenario "$SCENARIO" --core "$CORE" "${SETTINGS[@]}" > "$OUT/project-$r.json"
  echo "round $r/$ROUNDS: pinocchio ..." >&2
  taskset -c "$CORE" "$BIN" "$PIN_URDF" "$BASE" "$TIP" "${SETTINGS[1]}" "${SETTINGS[3]}" "${SETTINGS[5]}" "${SETTINGS[7]}" \
    > "$OUT/pinocchio-$r.json"
  files+=("$OUT/project-$r.json" "$OUT/pinocchio-$r.json")
done
"$PY" "$HERE/compare.py" --out "$OUT/compare.json" --statistic "${STATISTIC:-min}" --build "$BUILD" --core "$CORE" \
  --cxx "$("$CXX" --version | head -1) ${FLAGS[*]}" --rust "$(rustc --version), release, target features $RUST_FLAGS" \
  "${files[@]}"
