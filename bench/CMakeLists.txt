# C++ benchmarks. Built in CI and run once on a tiny generated scene as a smoke test; timings
# are printed, never asserted. The scene generators and the PLY reader are the test suite's
# (tests/cpp/scenes.cpp), compiled in here so that there is one of each.
add_executable(hitscan_bench_trace bench_trace.cpp ${PROJECT_SOURCE_DIR}/tests/cpp/scenes.cpp)
target_include_directories(hitscan_bench_trace PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                       ${PROJECT_SOURCE_DIR}/tests/cpp)
get_filename_component(HITSCAN_SHARED_SCENES "${PROJECT_SOURCE_DIR}/../shared/scenes" ABSOLUTE)
target_compile_definitions(hitscan_bench_trace PRIVATE
                           HITSCAN_SHARED_SCENES_DIR="${HITSCAN_SHARED_SCENES}")
target_link_libraries(hitscan_bench_trace PRIVATE hitscan::hitscan hitscan_warnings)

# Smoke test: every registered structure (naive included) on 2000 triangles, 2000 rays per
# type; fails only if it crashes or the structures disagree on hit counts.
add_test(NAME bench_trace_smoke
         COMMAND hitscan_bench_trace --soup 2000 --rays 2000 --runs 2 --threads 0)
add_test(NAME bench_trace_smoke_json
         COMMAND hitscan_bench_trace --soup 500 --rays 500 --runs 1 --threads 1 --json)
set_tests_properties(bench_trace_smoke bench_trace_smoke_json PROPERTIES LABELS bench TIMEOUT 120)

# Build time per phase of the default structure (bench/build_vs_embree.sh puts it next to
# Embree 3's build). Smoke test on a small soup: timings printed, never asserted.
add_executable(hitscan_bench_build bench_build.cpp ${PROJECT_SOURCE_DIR}/tests/cpp/scenes.cpp)
target_include_directories(hitscan_bench_build PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                       ${PROJECT_SOURCE_DIR}/tests/cpp)
target_compile_definitions(hitscan_bench_build PRIVATE
                           HITSCAN_SHARED_SCENES_DIR="${HITSCAN_SHARED_SCENES}")
target_link_libraries(hitscan_bench_build PRIVATE hitscan::hitscan hitscan_warnings)
add_test(NAME bench_build_smoke COMMAND hitscan_bench_build --soup 20000 --runs 1 --threads 1,2)
set_tests_properties(bench_build_smoke PROPERTIES LABELS bench TIMEOUT 120)

# Embree 3 peer for `hitscan bench --compare embree` (python/hitscan/bench.py runs it): built
# only where Embree 3 is installed (Debian: libembree-dev, which tools/setup.sh installs).
# It links Embree and the standard library only, not hitscan.
# Peers are third-party code timed against hitscan: sanitizer builds skip them (instrumenting
# them checks nothing of ours and costs a build).
if(NOT HITSCAN_SANITIZE)
  find_package(embree 3 QUIET)
endif()
if(HITSCAN_SANITIZE)
  message(STATUS "hitscan: sanitizer build; the bench peers are not built")
elseif(embree_FOUND)
  find_package(Threads REQUIRED)
  add_executable(hitscan_embree3_peer embree3_peer.cpp)
  target_link_libraries(hitscan_embree3_peer PRIVATE embree Threads::Threads hitscan_warnings)
  message(STATUS "hitscan: Embree ${EMBREE_VERSION} found; building hitscan_embree3_peer")
else()
  message(STATUS "hitscan: Embree 3 not found (Debian: libembree-dev); hitscan_embree3_peer "
                 "not built, so bench --compare embree will lack that peer")
endif()

# tinybvh peer for `hitscan bench --compare tinybvh`: built only where tinybvh's single header
# is found (a peer's third-party header, never copied here nor included by the library). One
# translation unit holds its implementation; BVH8_CPU needs AVX2 and FMA at compile time, so
# this target alone gets them (no fast-math: it breaks tinybvh's miss handling). SYSTEM keeps
# the header's own warnings out of ours.
set(HITSCAN_TINYBVH_DIR "${PROJECT_SOURCE_DIR}/../shared/peers/tinybvh" CACHE PATH
    "folder holding tinybvh's tiny_bvh.h, for the bench peer hitscan_tinybvh_peer")
if(HITSCAN_SANITIZE)
  # (see the Embree 3 peer above)
elseif(EXISTS "${HITSCAN_TINYBVH_DIR}/tiny_bvh.h" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  find_package(Threads REQUIRED)
  add_executable(hitscan_tinybvh_peer tinybvh_peer.cpp)
  target_include_directories(hitscan_tinybvh_peer SYSTEM PRIVATE "${HITSCAN_TINYBVH_DIR}")
  target_compile_options(hitscan_tinybvh_peer PRIVATE -mavx2 -mfma)
  target_link_libraries(hitscan_tinybvh_peer PRIVATE Threads::Threads hitscan_warnings)
  message(STATUS "hitscan: tinybvh found in ${HITSCAN_TINYBVH_DIR}; building "
                 "hitscan_tinybvh_peer")
else()
  message(STATUS "hitscan: hitscan_tinybvh_peer not built (it needs tiny_bvh.h in "
                 "HITSCAN_TINYBVH_DIR=${HITSCAN_TINYBVH_DIR} and an x86-64 target), so bench "
                 "--compare tinybvh will lack that peer")
endif()

# The GPU check of cuda.bvh2 (bench/gpu_check.sh runs it on a GPU machine). Here it runs only
# the random-soup agreement, and reports "skipped" (exit 3) where no CUDA device can be used.
add_executable(hitscan_gpu_check gpu_check.cpp ${PROJECT_SOURCE_DIR}/tests/cpp/scenes.cpp)
target_include_directories(hitscan_gpu_check PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                     ${PROJECT_SOURCE_DIR}/tests/cpp)
target_compile_definitions(hitscan_gpu_check PRIVATE
                           HITSCAN_SHARED_SCENES_DIR="${HITSCAN_SHARED_SCENES}")
target_link_libraries(hitscan_gpu_check PRIVATE hitscan::hitscan hitscan_warnings)
add_test(NAME gpu_check_soups COMMAND hitscan_gpu_check --quick --scenes /nonexistent)
set_tests_properties(gpu_check_soups PROPERTIES LABELS "bench;cuda" TIMEOUT 300 SKIP_RETURN_CODE 3)
