# One static library for all of hitscan; the module rule is enforced by tests/python/test_layering.py.
add_library(hitscan STATIC
  parallel/thread_pool.cpp
  simd/cpu.cpp
  layouts/bvh2.cpp
  layouts/bvhn.cpp
  builders/collapse.cpp
  builders/cost_model.cpp
  builders/median.cpp
  builders/binned_sah.cpp
  builders/sweep_sah.cpp
  builders/spatial_split.cpp
  layouts/kdtree.cpp
  builders/kdtree_sah.cpp
  query/kdtree_structure.cpp
  optimize/refit.cpp
  optimize/reinsertion.cpp
  layouts/octree.cpp
  builders/octree.cpp
  query/octree_structure.cpp
  query/dacrt_structure.cpp
  metrics/tree_quality.cpp
  traversal/ray_order.cpp
  traversal/wide.cpp
  traversal/wide_scalar.cpp
  traversal/wide_sse4.cpp
  traversal/wide_avx2.cpp
  traversal/wide_avx512.cpp
  query/mesh.cpp
  query/validate_input.cpp
  query/node_boxes.cpp
  query/naive_structure.cpp
  query/bvh2_structure.cpp
  query/wide_structure.cpp
  query/registry.cpp
  query/batch_run.cpp
  query/accel.cpp
  query/instances.cpp
  query/all_hits.cpp
  query/point_queries.cpp
  query/winding_number.cpp
  query/memory_check.cpp
  layouts/gpu_bvh2.cpp
  query/cuda_structure.cpp
)
add_library(hitscan::hitscan ALIAS hitscan)
target_include_directories(hitscan
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
find_package(Threads REQUIRED)
# The SIMD kernels must give bitwise the results of the scalar tests: no fused multiply-adds.
target_compile_options(hitscan PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>)
# The wide kernels' per-packet set-up loops (wide_packet.inl) select with comparisons: without
# the semantics of floating-point traps (never enabled here; values are unchanged) GCC turns
# them into blends and vectorizes them for SSE4 and AVX2 as well, not only with AVX-512 masks.
set_source_files_properties(traversal/wide_scalar.cpp traversal/wide_sse4.cpp
  traversal/wide_avx2.cpp traversal/wide_avx512.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
# The scalar kernel is only the fallback of CPUs without SSE4.2: at -O3 GCC spends minutes
# unrolling its emulated 16-lane packet loops (the longest compile of the library, several
# times any other); -O1 takes a fraction of that, with the same IEEE results.
# Sanitizer builds compile the library at -O1 (what ASan recommends): the tests spend nearly
# all their time in it (naive's answers, the builds), some 3x faster than at -O0, while the
# tests themselves stay at -O0, which halves their compile. The scalar kernel is compiled
# there without the sanitizers: instrumented, it took over 12 minutes of CPU at -O1 and ran
# 10x slower than the others at -O0; every line of it is the SIMD kernels' template code,
# which are instrumented.
if(HITSCAN_SANITIZE OR HITSCAN_TSAN)
  target_compile_options(hitscan PRIVATE $<$<AND:$<CONFIG:Debug>,$<COMPILE_LANGUAGE:CXX>>:-O1>)
  set_property(SOURCE traversal/wide_scalar.cpp APPEND PROPERTY COMPILE_OPTIONS
    -fno-sanitize=all)
endif()
# ThreadSanitizer looks for races between threads, and the wide kernels share nothing between
# them (each ray's state is its own): left uninstrumented, they compile in a fraction of the
# time and cannot report a false race.
if(HITSCAN_TSAN)
  set_property(SOURCE traversal/wide_sse4.cpp traversal/wide_avx2.cpp traversal/wide_avx512.cpp
    APPEND PROPERTY COMPILE_OPTIONS -fno-sanitize=all)
endif()
set_property(SOURCE traversal/wide_scalar.cpp APPEND PROPERTY COMPILE_OPTIONS -O1)
target_link_libraries(hitscan PUBLIC Threads::Threads PRIVATE hitscan_warnings)
# cuda.bvh2's kernels, or the stub that reports why there are none (cmake/HitscanCuda.cmake).
if(HITSCAN_HAS_CUDA)
  target_sources(hitscan PRIVATE cuda/device_bvh2.cu)
  hitscan_cuda_target(hitscan)
  # The stub is compiled (never linked) here too, so that builds with nvcc keep it compiling.
  add_library(hitscan_cuda_stub_check OBJECT cuda/device_none.cpp)
  target_include_directories(hitscan_cuda_stub_check PRIVATE ${PROJECT_SOURCE_DIR}/include
                                                             ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(hitscan_cuda_stub_check PRIVATE hitscan_warnings)
else()
  target_sources(hitscan PRIVATE cuda/device_none.cpp)
endif()

# find_package(hitscan) for C++ embedders (not part of the Python wheel).
if(NOT HITSCAN_BUILD_PYTHON)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS hitscan hitscan_warnings EXPORT hitscanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/hitscan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT hitscanTargets NAMESPACE hitscan:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hitscan)
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/hitscanConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/hitscanConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hitscan)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/hitscanConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/hitscanConfig.cmake
    ${CMAKE_CURRENT_BINARY_DIR}/hitscanConfigVersion.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hitscan)
endif()
