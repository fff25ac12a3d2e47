# One static library for all of hitscan; the module rule is enforced by tests/python/test_layering.py.
add_library(hitscan STATIC
  parallel/thread_pool.cpp
  layouts/bvh2.cpp
  builders/median.cpp
  query/mesh.cpp
  query/validate_input.cpp
  query/registry.cpp
  query/accel.cpp
)
add_library(hitscan::hitscan ALIAS hitscan)
target_include_directories(hitscan
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(hitscan PUBLIC Threads::Threads PRIVATE hitscan_warnings)
