cmake_minimum_required(VERSION 3.22)

# The version lives in include/hitscan/version.hpp only; pyproject reads it from there too.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/include/hitscan/version.hpp" _hs_version_line
     REGEX "^#define HITSCAN_VERSION_STRING ")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" HITSCAN_VERSION "${_hs_version_line}")
project(hitscan VERSION ${HITSCAN_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HITSCAN_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(HITSCAN_BUILD_BENCH "Build the C++ benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(HITSCAN_BUILD_EXAMPLES "Build the examples" ${PROJECT_IS_TOP_LEVEL})
option(HITSCAN_BUILD_PYTHON "Build the Python extension (set by scikit-build-core)" OFF)
option(HITSCAN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HITSCAN_TSAN "Build with ThreadSanitizer; the C++ suite is then the concurrency tests" OFF)
if(HITSCAN_SANITIZE AND HITSCAN_TSAN)
  message(FATAL_ERROR "HITSCAN_SANITIZE and HITSCAN_TSAN exclude each other (one sanitizer "
                      "runtime per build)")
endif()
set(HITSCAN_CUDA AUTO CACHE STRING
    "CUDA structures (cuda.*): AUTO builds them when nvcc is found, ON requires nvcc, OFF never")
set_property(CACHE HITSCAN_CUDA PROPERTY STRINGS AUTO ON OFF)

include(cmake/HitscanCuda.cmake)
include(cmake/HitscanWarnings.cmake)
if(HITSCAN_SANITIZE)
  # Host code only: nvcc knows no -fsanitize, and the device code is not instrumented.
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=address,undefined>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-omit-frame-pointer>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-sanitize-recover=all>)
  add_link_options(-fsanitize=address,undefined)
elseif(HITSCAN_TSAN)
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=thread>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-omit-frame-pointer>)
  add_link_options(-fsanitize=thread)
endif()

add_subdirectory(src)
if(HITSCAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
if(HITSCAN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(HITSCAN_BUILD_EXAMPLES)
  if(NOT HITSCAN_BUILD_TESTS)
    enable_testing()
  endif()
  add_subdirectory(examples)
endif()
if(HITSCAN_BUILD_PYTHON)
  add_subdirectory(python)
endif()
