# One GoogleTest binary for the whole C++ suite; every TEST becomes its own ctest entry.
# GoogleTest comes from the system (Debian libgtest-dev), never downloaded.
find_package(GTest REQUIRED)

file(GLOB HITSCAN_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
if(HITSCAN_TSAN)  # ThreadSanitizer: the tests of concurrent callers, the pool and interruption
  set(HITSCAN_TEST_SOURCES test_concurrency.cpp test_interrupt.cpp test_task_group.cpp scenes.cpp)
endif()
add_executable(hitscan_tests ${HITSCAN_TEST_SOURCES})
# White-box tests: they include src/ headers (triangle test, layouts, builders) directly.
target_include_directories(hitscan_tests PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                 ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hitscan_tests PRIVATE hitscan::hitscan hitscan_warnings GTest::gtest_main)
# The shared benchmark scenes live beside the repository; tests that need them skip when absent.
get_filename_component(HITSCAN_SHARED_SCENES "${PROJECT_SOURCE_DIR}/../shared/scenes" ABSOLUTE)
target_compile_definitions(hitscan_tests PRIVATE
                           HITSCAN_SHARED_SCENES_DIR="${HITSCAN_SHARED_SCENES}")
# Unoptimised or sanitizer builds: the naive-dominated tests on the big scenes use fewer rays.
if(HITSCAN_TSAN)
  target_compile_definitions(hitscan_tests PRIVATE HITSCAN_TEST_SLOW_BUILD=1 HITSCAN_TEST_TSAN=1)
elseif(HITSCAN_SANITIZE)
  target_compile_definitions(hitscan_tests PRIVATE HITSCAN_TEST_SLOW_BUILD=1)
else()
  target_compile_definitions(hitscan_tests PRIVATE $<$<CONFIG:Debug>:HITSCAN_TEST_SLOW_BUILD=1>)
endif()

include(GoogleTest)
# DISCOVERY_TIMEOUT: listing the tests is instant, but a sanitizer build starts slowly.
gtest_discover_tests(hitscan_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cpp)
