#!/usr/bin/env bash
# Instruction counts of the trace kernels under callgrind: unlike timings, they do not move
# with machine load, so two commits can be compared on a busy machine.
#
#   bench/callgrind.sh [scene.ply] [extra hitscan_bench_trace options]
#
# Runs hitscan_bench_trace once per registered structure on a small ray set, single-threaded,
# counting only the measured region (hitscan_bench_trace_region: the queries, not the build
# or the scene generation), and prints the instruction count (Ir) per structure. The raw
# profiles stay in $OUT_DIR for callgrind_annotate / kcachegrind.
# Environment: BUILD_DIR (default build/release), OUT_DIR (default $BUILD_DIR/callgrind),
# RAYS (default 4000), SOUP (default 20000 triangles, when no scene is given), NAIVE=1 to
# include the naive reference (slow under valgrind), STRUCTURES (default: every registered one;
# "bvh8@scalar bvh8@avx2" names kernels; valgrind runs no AVX-512, so auto means avx2 there).
set -euo pipefail

BUILD_DIR=${BUILD_DIR:-build/release}
OUT_DIR=${OUT_DIR:-$BUILD_DIR/callgrind}
RAYS=${RAYS:-4000}
SOUP=${SOUP:-20000}
BIN="$BUILD_DIR/bench/hitscan_bench_trace"

if [[ ! -x "$BIN" ]]; then
  echo "callgrind.sh: $BIN not found; build first: cmake --preset release && cmake --build build/release" >&2
  exit 2
fi
if ! command -v valgrind >/dev/null; then
  echo "callgrind.sh: valgrind not installed (apt-get install valgrind)" >&2
  exit 2
fi
mkdir -p "$OUT_DIR"

printf '%-16s %16s\n' structure "Ir (queries)"
for structure in ${STRUCTURES:-$("$BIN" --list)}; do
  if [[ "$structure" == naive && "${NAIVE:-0}" != 1 ]]; then continue; fi
  out="$OUT_DIR/callgrind.$structure.out"
  valgrind --tool=callgrind --collect-atstart=no --toggle-collect=hitscan_bench_trace_region \
    --callgrind-out-file="$out" \
    "$BIN" --soup "$SOUP" --rays "$RAYS" --runs 1 --threads 1 \
    --structures "$structure" "$@" >/dev/null 2>"$out.log"
  # The "summary:" line of a callgrind profile holds the total Ir of the collected region.
  ir=$(awk '/^summary:/ {print $2}' "$out")
  printf '%-16s %16s\n' "$structure" "$ir"
done
echo "profiles in $OUT_DIR (callgrind_annotate $OUT_DIR/callgrind.<structure>.out)"
