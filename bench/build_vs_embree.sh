#!/usr/bin/env bash
# Build time of the default structure against Embree 3's, side by side: per scene and thread
# count, ROUNDS alternating rounds of hitscan_bench_build (Accel::build of bvh8, median of RUNS)
# and hitscan_embree3_peer (rtcCommitScene at --quality, median of RUNS), then the median over
# the rounds of each, their ratio and Mtriangles/s. Alternating keeps a load change on the
# shared machine from landing on one side only; the spread over rounds is printed as noise.
#
#   bench/build_vs_embree.sh [scene.ply ...]
#
# Environment: BUILD_DIR (default build/release), ROUNDS (5), RUNS (3), THREADS ("1 2"),
# QUALITY (medium), STRUCTURE (bvh8), OLD_BENCH (a second hitscan_bench_build, e.g. one built
# from an older commit, timed in the same rounds as a third column).
set -euo pipefail

BUILD_DIR=${BUILD_DIR:-build/release}
ROUNDS=${ROUNDS:-5}
RUNS=${RUNS:-3}
THREADS=${THREADS:-"1 2"}
QUALITY=${QUALITY:-medium}
STRUCTURE=${STRUCTURE:-bvh8}
OURS="$BUILD_DIR/bench/hitscan_bench_build"
EMBREE="$BUILD_DIR/bench/hitscan_embree3_peer"
SCENES_DIR=$(cd "$(dirname "$0")/../.." && pwd)/shared/scenes
if [[ $# -eq 0 ]]; then
  set -- "$SCENES_DIR/sibenik.ply" "$SCENES_DIR/crytek_sponza.ply" "$SCENES_DIR/bunny.ply"
fi
for bin in "$OURS" "$EMBREE"; do
  if [[ ! -x "$bin" ]]; then
    echo "build_vs_embree.sh: $bin not found (build first; the peer needs libembree-dev)" >&2
    exit 2
  fi
done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# median and spread (max/min - 1) of the numbers on stdin
stats() { sort -g | awk '{v[NR]=$1} END {m = NR % 2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2;
  printf "%.4f %.0f\n", m, (v[NR]/v[1]-1)*100}'; }
json_field() { python3 -c "import json,sys; d=json.loads(sys.stdin.readline()); print($1)"; }

printf '%-16s %8s %7s %7s %10s %10s %7s %8s %8s' scene triangles threads rounds "ours s" \
  "embree s" ratio "our Mt/s" "emb Mt/s"
[[ -n "${OLD_BENCH:-}" ]] && printf ' %10s %7s' "old s" "old/emb"
printf '   (spread over rounds, %%: ours/embree%s)\n' "${OLD_BENCH:+/old}"
for scene in "$@"; do
  "$OURS" "$scene" --write-embree-input "$tmp"
  for t in $THREADS; do
    : >"$tmp/ours" ; : >"$tmp/embree" ; : >"$tmp/old"
    for ((r = 0; r < ROUNDS; ++r)); do
      "$OURS" "$scene" --structure "$STRUCTURE" --runs "$RUNS" --threads "$t" --json |
        json_field 'd["build_s"]' >>"$tmp/ours"
      "$EMBREE" --mesh "$tmp/mesh.bin" --rays one="$tmp/one.rays" --modes single \
        --threads "$t" --repeat "$RUNS" --quality "$QUALITY" |
        json_field "d['build_seconds']['$t']" >>"$tmp/embree"
      if [[ -n "${OLD_BENCH:-}" ]]; then
        "$OLD_BENCH" "$scene" --structure "$STRUCTURE" --runs "$RUNS" --threads "$t" --json |
          json_field 'd["build_s"]' >>"$tmp/old"
      fi
    done
    tris=$(python3 -c "import struct; f=open('$tmp/mesh.bin','rb'); f.read(16); print(struct.unpack('<Q', f.read(8))[0])")
    read -r ours ours_spread < <(stats <"$tmp/ours")
    read -r emb emb_spread < <(stats <"$tmp/embree")
    printf '%-16s %8s %7s %7s %10.4f %10.4f %7.2f %8.2f %8.2f' "$(basename "$scene" .ply)" \
      "$tris" "$t" "$ROUNDS" "$ours" "$emb" "$(echo "$ours / $emb" | bc -l)" \
      "$(echo "$tris / $ours / 1000000" | bc -l)" "$(echo "$tris / $emb / 1000000" | bc -l)"
    spread="$ours_spread/$emb_spread"
    if [[ -n "${OLD_BENCH:-}" ]]; then
      read -r old old_spread < <(stats <"$tmp/old")
      printf ' %10.4f %7.2f' "$old" "$(echo "$old / $emb" | bc -l)"
      spread="$spread/$old_spread"
    fi
    printf '   (%s)\n' "$spread"
  done
done
echo "ratio: our build time / Embree 3's ($QUALITY quality, robust off), the same thread count"
