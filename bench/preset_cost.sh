#!/usr/bin/env bash
# What each build preset costs to build and what it gains in the trace, in instructions
# (callgrind: independent of the machine's load), single-threaded:
#   build Ir/tri: instructions of one Accel::build per triangle (hitscan_bench_build --runs 1
#                 builds three times under Accel::build: warm-up, timed run, traced tree);
#   Ir/ray:       instructions per ray of each ray kind of hitscan_bench_build --trace (its
#                 primary, random and shadow rays, as bench_trace makes them), one profile
#                 dumped per kind;
#   SAH:          the cost of the structure's tree (Accel::stats().sah_cost).
# valgrind runs no AVX-512, so the kernel is the AVX2 one.
#
#   bench/preset_cost.sh [scene.ply ...]
#
# Environment: BUILD_DIR (default build/release), PRESETS ("fast balanced best"), RAYS (4096),
# OPTIMIZE_ITERATIONS (unset: each preset's own), OUT_DIR (default $BUILD_DIR/preset_cost).
set -euo pipefail

BUILD_DIR=${BUILD_DIR:-build/release}
PRESETS=${PRESETS:-"fast balanced best"}
RAYS=${RAYS:-4096}
OUT_DIR=${OUT_DIR:-$BUILD_DIR/preset_cost}
BIN="$BUILD_DIR/bench/hitscan_bench_build"
SCENES_DIR=$(cd "$(dirname "$0")/../.." && pwd)/shared/scenes
[[ $# -eq 0 ]] && set -- "$SCENES_DIR/sibenik.ply" "$SCENES_DIR/crytek_sponza.ply" "$SCENES_DIR/bunny.ply"
[[ -x "$BIN" ]] || { echo "preset_cost.sh: $BIN not found; build first" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "preset_cost.sh: valgrind not installed" >&2; exit 2; }
mkdir -p "$OUT_DIR"
extra=()
[[ -n "${OPTIMIZE_ITERATIONS:-}" ]] && extra=(--optimize-iterations "$OPTIMIZE_ITERATIONS")

printf '%-14s %-9s %12s %9s %12s %12s %12s\n' scene preset "build Ir/tri" SAH \
  "primary Ir" "random Ir" "shadow Ir"
for scene in "$@"; do
  name=$(basename "$scene" .ply)
  for preset in $PRESETS; do
    base="$OUT_DIR/$name.$preset"
    rm -f "$base".build.out* "$base".trace.out*
    valgrind --tool=callgrind --collect-atstart=no --toggle-collect='hitscan::Accel::build*' \
      --callgrind-out-file="$base.build.out" \
      "$BIN" "$scene" --preset "$preset" --runs 1 --threads 1 --trace "$RAYS" "${extra[@]}" \
      --json >"$base.json" 2>"$base.build.log"
    valgrind --tool=callgrind --collect-atstart=no \
      --toggle-collect=hitscan_bench_build_trace_region \
      --dump-after=hitscan_bench_build_trace_region --callgrind-out-file="$base.trace.out" \
      "$BIN" "$scene" --preset "$preset" --runs 1 --threads 1 --trace "$RAYS" "${extra[@]}" \
      --json >/dev/null 2>"$base.trace.log"
    python3 - "$base" <<'EOF'
import glob, json, re, sys
base = sys.argv[1]
d = json.loads(open(base + ".json").readline())
def summary(path):
    for line in open(path):
        if line.startswith("summary:") or line.startswith("totals:"):
            return int(line.split()[1])
    return 0
build_ir = summary(base + ".build.out") / 3  # warm-up, timed run, traced tree
# One dump per traced kind, in the order the bench traces them.
dumps = sorted((p for p in glob.glob(base + ".trace.out*") if re.search(r"\.\d+$", p)),
               key=lambda p: int(p.rsplit(".", 1)[1]))
kinds = ["primary", "random", "shadow"]
per_ray = []
for kind, path in zip(kinds, dumps):
    per_ray.append(summary(path) / d[kind]["rays"])
print("%-14s %-9s %12.0f %9.2f %12.1f %12.1f %12.1f" % (
    d["scene"].replace(".ply", ""), base.rsplit(".", 1)[1], build_ir / d["triangles"],
    d["sah_structure"], *per_ray))
EOF
  done
done
echo "profiles in $OUT_DIR"
