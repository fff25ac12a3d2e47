// Umbrella header: everything a C++ embedder needs.
#pragma once

#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "hitscan/instances.hpp"
#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "hitscan/types.hpp"
#include "hitscan/version.hpp"
