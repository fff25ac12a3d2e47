# Examples, built and run by ctest so that they never rot.
add_executable(example_minimal minimal.cpp)
target_link_libraries(example_minimal PRIVATE hitscan::hitscan hitscan_warnings)
add_test(NAME example_minimal COMMAND example_minimal)
set_tests_properties(example_minimal PROPERTIES LABELS example
                     PASS_REGULAR_EXPRESSION "ray 0: triangle 0 at t = 1")
