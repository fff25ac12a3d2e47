# CUDA for the cuda.* structures: HITSCAN_CUDA=AUTO enables it when nvcc is found, ON fails
# without it, OFF never looks. Sets HITSCAN_HAS_CUDA and defines hitscan_cuda_target().
#
# Targets: sm_90 machine code (H100) and compute_75 PTX, which the driver compiles at load time
# for any other GPU CUDA 13 supports. The runtime is linked statically (cudart_static), so the
# library and the Python wheel need no libcudart on machines without CUDA; there
# cudaGetDeviceCount fails and cuda.* structures are reported unavailable.
set(HITSCAN_HAS_CUDA OFF)
if(NOT HITSCAN_CUDA MATCHES "^(AUTO|ON|OFF)$")
  message(FATAL_ERROR "HITSCAN_CUDA=${HITSCAN_CUDA}; expected AUTO, ON or OFF")
endif()
if(NOT HITSCAN_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90-real 75-virtual)
    endif()
    enable_language(CUDA)
    # CMake before 3.26 knows no C++20 flag for nvcc; nvcc 12+ takes -std=c++20.
    if(NOT CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
      set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
      set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
    endif()
    find_package(CUDAToolkit REQUIRED)
    set(HITSCAN_HAS_CUDA ON)
    message(STATUS "hitscan: CUDA ${CMAKE_CUDA_COMPILER_VERSION} found; building cuda.* "
                   "structures for ${CMAKE_CUDA_ARCHITECTURES}")
  elseif(HITSCAN_CUDA STREQUAL "ON")
    message(FATAL_ERROR "HITSCAN_CUDA=ON but no CUDA compiler was found (set CMAKE_CUDA_COMPILER "
                        "or put nvcc on the PATH)")
  else()
    message(STATUS "hitscan: no CUDA compiler found; cuda.* structures will be unavailable")
  endif()
endif()

# Device code flags: C++20 as the host code, no fused multiply-adds (the triangle test must
# give the CPU's t, u, v bit for bit), constexpr standard functions (std::min, Vec3f's []) in
# device code; host-compiler warnings through -Xcompiler.
function(hitscan_cuda_target target)
  set_target_properties(${target} PROPERTIES CUDA_STANDARD 20 CUDA_STANDARD_REQUIRED ON
                                             CUDA_EXTENSIONS OFF CUDA_RUNTIME_LIBRARY Static)
  target_compile_options(${target} PRIVATE
                         "$<$<COMPILE_LANGUAGE:CUDA>:--fmad=false;--expt-relaxed-constexpr;-Xcompiler=-Wall,-Wextra,-ffp-contract=off>")
  target_link_libraries(${target} PRIVATE CUDA::cudart_static)
endfunction()
