#!/usr/bin/env bash
# Every test on a fresh machine: set up, then the C++ suite in release and under ASan+UBSan
# (ctest), the Python suite against the installed package (pytest), and a benchmark smoke run.
set -euo pipefail
source "$(dirname "$0")/setup.sh"
jobs=${HITSCAN_JOBS:-2}
for preset in release dev; do
  echo "== C++ tests ($preset)"
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
  ctest --preset "$preset" -j "$jobs"
done
echo "== Python tests"
python -m pytest -q
echo "== benchmark smoke run"
hitscan bench bunny --size 64x48 --repeat 1 --compare embree,tinybvh
