#!/usr/bin/env bash
# The main job on a fresh machine: set up, build and install, render the default scene (the
# Stanford Bunny) to out/bunny.png, and print the benchmark table against Embree.
set -euo pipefail
source "$(dirname "$0")/setup.sh"
mkdir -p out
# The Embree 3 peer of the comparison is a small C++ driver (bench/embree3_peer.cpp).
if cmake --preset release >/dev/null && cmake --build --preset release -j "${HITSCAN_JOBS:-2}" \
    --target hitscan_embree3_peer >/dev/null 2>&1; then
  echo "== built the Embree 3 driver (build/release/bench/hitscan_embree3_peer)"
else
  echo "== could not build the Embree 3 driver (is libembree-dev installed?); comparing with Embree 4 only"
fi
hitscan render bunny -o out/bunny.png
hitscan bench bunny --compare embree --json out/bench_bunny.json
echo "== wrote out/bunny.png and out/bench_bunny.json"
