#!/usr/bin/env bash
# The GPU check of cuda.bvh2 (issue 10) in one call on a GPU machine: build with CUDA for
# sm_90, run the CUDA tests of the C++ suite where GoogleTest is installed, then
# hitscan_gpu_check (bench/gpu_check.cpp): agreement with naive on random soups and with bvh8
# on the shared scenes for every kernel configuration, and the MRays/s table of the four ray
# kinds. Sized for a 16-core H100 machine: about 2 minutes of build, 1-3 of checks.
#
#   bash bench/gpu_check.sh [hitscan_gpu_check options]
#
# Scenes: $HITSCAN_SCENES, else shared/scenes in the checkout (copy /work/shared/scenes there
# before the call: the device copy carries shared/ but not ../shared), else ../shared/scenes.
# Build folder: $GPU_CHECK_BUILD (default build/gpu; an existing one is reused). Logs and the
# table go to $OUT (the device tool's folder) or /tmp/gpu_check. Exit status: 0 passed,
# 1 disagreement, 3 no usable GPU (said why), other: build or test failure.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-/tmp/gpu_check}
mkdir -p "$out"
build=${GPU_CHECK_BUILD:-build/gpu}
jobs=$(nproc)
[ -x /usr/local/cuda/bin/nvcc ] && export PATH="/usr/local/cuda/bin:$PATH"
start=$(date +%s)

echo "== machine"
nvidia-smi -L 2>/dev/null || echo "nvidia-smi: no GPU listed (or not installed)"
command -v nvcc >/dev/null && nvcc --version | tail -1 || echo "nvcc: not found"
echo "$(nproc) cores"

scenes=""
for d in "${HITSCAN_SCENES:-}" shared/scenes ../shared/scenes; do
  if [ -n "$d" ] && [ -f "$d/sibenik.ply" ]; then scenes=$(cd "$d" && pwd); break; fi
done
echo "scenes: ${scenes:-none found (the scene rows will be skipped)}"

echo "== build ($build)"
tests=OFF
[ -f /usr/include/gtest/gtest.h ] && tests=ON
gen=()
command -v ninja >/dev/null && [ ! -f "$build/Makefile" ] && gen=(-G Ninja)
if ! cmake -S . -B "$build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release -DHITSCAN_CUDA=ON \
     -DHITSCAN_BUILD_TESTS=$tests -DHITSCAN_BUILD_EXAMPLES=OFF >"$out/configure.log" 2>&1; then
  tail -20 "$out/configure.log"
  echo "gpu_check: configure failed (log: $out/configure.log)"
  exit 4
fi
targets=(hitscan_gpu_check)
[ "$tests" = ON ] && targets+=(hitscan_tests)
if ! cmake --build "$build" -j "$jobs" --target "${targets[@]}" >"$out/build.log" 2>&1; then
  grep -E "error|Error" "$out/build.log" | head -20
  echo "gpu_check: build failed (log: $out/build.log)"
  exit 4
fi
echo "built in $(( $(date +%s) - start )) s (C++ tests: $tests)"

status=0
if [ "$tests" = ON ]; then
  echo "== C++ tests: Cuda* (host traversal, sort key, availability, every configuration on the device)"
  "$build/tests/cpp/hitscan_tests" --gtest_filter='Cuda*' >"$out/tests.log" 2>&1 || status=1
  tail -4 "$out/tests.log"
else
  echo "== C++ tests: skipped (no GoogleTest here); hitscan_gpu_check checks agreement itself"
fi

echo "== hitscan_gpu_check"
timeout 420 "$build/bench/hitscan_gpu_check" ${scenes:+--scenes "$scenes"} "$@" | tee "$out/gpu_check.txt"
rc=${PIPESTATUS[0]}
echo "gpu_check: exit $rc (tests: $status) after $(( $(date +%s) - start )) s"
[ "$rc" -ne 0 ] && exit "$rc"
exit "$status"
