// hitscan version: the single source, read by CMake and by pyproject.toml.
#pragma once

#define HITSCAN_VERSION_MAJOR 0
#define HITSCAN_VERSION_MINOR 1
#define HITSCAN_VERSION_PATCH 0
#define HITSCAN_VERSION_STRING "0.1.0"
