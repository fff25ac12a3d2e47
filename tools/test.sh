#!/usr/bin/env bash
# Every test on a fresh machine: set up, then the C++ suite in release and under ASan+UBSan
# (ctest), its concurrency tests under ThreadSanitizer, the Python suite against the installed
# package (pytest), and a benchmark smoke run.
# Each phase prints its wall time, so that a slow CI run shows where the time went.
set -euo pipefail
phase_start=$SECONDS
phase() {  # phase NAME: closes the previous phase's clock and opens NAME's
  echo "== $1 (the phase before took $((SECONDS - phase_start)) s)"
  phase_start=$SECONDS
}
echo "== setup"
source "$(dirname "$0")/setup.sh"
jobs=${HITSCAN_JOBS:-2}
for preset in release dev tsan; do
  phase "C++ build ($preset)"
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
  phase "C++ tests ($preset)"
  if [ "$preset" = tsan ]; then
    # ThreadSanitizer's shadow memory wants a fixed address layout: without address-space
    # randomisation it runs on any kernel (some refuse a randomised one).
    setarch "$(uname -m)" -R ctest --preset "$preset" -j "$jobs"
  else
    ctest --preset "$preset" -j "$jobs"
  fi
done
phase "Python tests"
python -m pytest -q
phase "benchmark smoke run"
hitscan bench bunny --size 64x48 --repeat 1 --compare embree,tinybvh
phase "done: every test passed; $SECONDS s in all"
