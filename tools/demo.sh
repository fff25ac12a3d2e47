#!/usr/bin/env bash
# The main job on a fresh machine: set up, build and install, render the default scene (the
# Stanford Bunny) to out/bunny.png, and print the benchmark table against Embree.
set -euo pipefail
source "$(dirname "$0")/setup.sh"
mkdir -p out
hitscan render bunny -o out/bunny.png
hitscan bench bunny --compare embree --json out/bench_bunny.json
echo "== wrote out/bunny.png and out/bench_bunny.json"
