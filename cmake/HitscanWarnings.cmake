# One INTERFACE target carrying the warning flags, linked by every hitscan target.
add_library(hitscan_warnings INTERFACE)
target_compile_options(hitscan_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wno-sign-conversion
                       $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)  # GCC 12 false positives in std::string
