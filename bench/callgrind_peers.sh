#!/usr/bin/env bash
# Instructions per ray (callgrind) of bvh8 and of the C++ peers on the same ray files: the
# figure that does not move with machine load, for the comparison against Embree 3 and tinybvh.
#
#   bench/callgrind_peers.sh SCENE.ply RAYDIR [KIND ...]
#
# RAYDIR holds NAME.KIND.rays files from tools/dump_bench_rays.py (--subset 16384 is small
# enough for valgrind); NAME is the scene's file stem; KIND defaults to all four.
# hitscan: hitscan_bench_trace counts its query region only (hitscan_bench_trace_region), with
# the avx2 kernel (valgrind runs no AVX-512), packets on and off. The peers count the whole
# driver, so each is run on the rays and on the rays twice over; the difference, over the rays
# traced in addition (warm-up and one timed run: twice the ray count), cancels the build and
# the start-up and keeps the per-ray work, including the driver's copy of each ray into the
# peer's structures and of each answer out. Environment: BUILD_DIR (default build/release).
set -euo pipefail
scene=$1; raydir=$2; shift 2
kinds=${*:-primary shadow diffuse random}
BUILD_DIR=${BUILD_DIR:-build/release}
name=$(basename "$scene" .ply)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
python3 - "$scene" "$tmp/mesh.bin" <<'PY'
import sys, numpy as np, trimesh
m = trimesh.load(sys.argv[1], process=False, force="mesh")
v = np.ascontiguousarray(m.vertices, "<f4"); f = np.ascontiguousarray(m.faces, "<i4")
with open(sys.argv[2], "wb") as out:
    out.write(b"HSMESH01"); out.write(np.array([len(v), len(f)], "<u8").tobytes())
    out.write(v.tobytes()); out.write(f.tobytes())
PY
ir() { awk '/^summary:/ {print $2}' "$1"; }
count() { python3 -c "import sys, numpy as np; print(int(np.fromfile(sys.argv[1], '<u8', 1, offset=8)[0]))" "$1"; }
double_rays() {  # the same rays twice in one file
  python3 - "$1" "$2" <<'PY'
import sys, numpy as np
raw = open(sys.argv[1], "rb").read(); n = int(np.frombuffer(raw, "<u8", 1, 8)[0])
hdr, body = raw[:24], np.frombuffer(raw[24:], "<f4")
o, d, t0, t1 = body[:3*n], body[3*n:6*n], body[6*n:7*n], body[7*n:8*n]
with open(sys.argv[2], "wb") as out:
    out.write(hdr[:8] + np.array([2 * n], "<u8").tobytes() + hdr[16:])
    for a in (o, d, t0, t1): out.write(np.concatenate([a, a]).tobytes())
PY
}
peer_ir() {  # driver args...: Ir per ray by the difference of the single and doubled runs
  local file=$1 kind=$2; shift 2
  valgrind --tool=callgrind --callgrind-out-file="$tmp/a.out" "$@" --mesh "$tmp/mesh.bin" \
    --threads 1 --repeat 1 --rays "$kind=$file" >/dev/null 2>&1
  valgrind --tool=callgrind --callgrind-out-file="$tmp/b.out" "$@" --mesh "$tmp/mesh.bin" \
    --threads 1 --repeat 1 --rays "$kind=$tmp/double.rays" >/dev/null 2>&1
  echo $(( ($(ir "$tmp/b.out") - $(ir "$tmp/a.out")) / (2 * $(count "$file")) ))
}
printf '%-28s' "$name"; for k in $kinds; do printf '%9s' "$k"; done; echo
rows=("bvh8@avx2 packets" "bvh8@avx2 no-packets" "embree3 medium packet16" "embree3 medium single"
      "embree3 high packet16" "tinybvh bvh8_cpu hq")
for row in "${rows[@]}"; do
  printf '%-28s' "$row"
  for k in $kinds; do
    file="$raydir/$name.$k.rays"; set -- $row
    case $1 in
      bvh8@avx2)
        extra=(); [[ $2 == no-packets ]] && extra=(--no-packets)
        valgrind --tool=callgrind --collect-atstart=no --toggle-collect=hitscan_bench_trace_region \
          --callgrind-out-file="$tmp/h.out" "$BUILD_DIR/bench/hitscan_bench_trace" "$scene" \
          --runs 1 --threads 1 --structures bvh8@avx2 "${extra[@]}" --ray-file "$k=$file" \
          >/dev/null 2>&1
        v=$(( $(ir "$tmp/h.out") / $(count "$file") )) ;;
      embree3)
        bin="$BUILD_DIR/bench/hitscan_embree3_peer"; [[ -x $bin ]] || { printf '%9s' -; continue; }
        double_rays "$file" "$tmp/double.rays"
        v=$(peer_ir "$file" "$k" "$bin" --quality "$2" --modes "$3") ;;
      tinybvh)
        bin="$BUILD_DIR/bench/hitscan_tinybvh_peer"; [[ -x $bin ]] || { printf '%9s' -; continue; }
        double_rays "$file" "$tmp/double.rays"
        v=$(peer_ir "$file" "$k" "$bin" --layouts "$2" --builds "$3") ;;
    esac
    printf '%9s' "$v"
  done
  echo
done
