# One INTERFACE target carrying the warning flags, linked by every hitscan target.
add_library(hitscan_warnings INTERFACE)
# C++ sources only: nvcc takes host-compiler warnings through -Xcompiler (cmake/HitscanCuda.cmake).
target_compile_options(hitscan_warnings INTERFACE
                       "$<$<COMPILE_LANGUAGE:CXX>:-Wall;-Wextra;-Wpedantic;-Wshadow;-Wconversion;-Wno-sign-conversion>"
                       # GCC 12 false positives in std::string
                       $<$<AND:$<COMPILE_LANGUAGE:CXX>,$<CXX_COMPILER_ID:GNU>>:-Wno-restrict>)
