// Rays per second of every registered structure on one scene, per ray type, median of N runs
// (tinybvh speedtest / Embree verify style: the list comes from the registry, never from here).
//
//   hitscan_bench_trace [scene.ply] [--soup N] [--rays N] [--runs N] [--threads N]
//                       [--structures a,b,...] [--naive] [--json] [--list]
//                       [--ray-file NAME=PATH ...]
//
// The scene is a shared-format PLY (../shared/scenes) or, when none is given, a generated
// random soup. Ray types: "primary" (pinhole camera, coherent closest hit), "random" (random
// origins and directions, incoherent closest hit) and "shadow" (any hit from surface points
// to a point light). naive is skipped on large scenes unless --naive is given. Every
// structure must find the same number of hits per ray type (exit status 1 otherwise); timings
// are printed, never judged. --json prints one JSON object per line instead of the table.
// --ray-file replaces the generated ray sets with rays from files in the format bench.py
// writes for the Embree 3 peer ("HSRAYS01", see bench/embree3_peer.cpp): the exact rays of
// `hitscan bench`, for profiling or callgrind on them (tools/dump_bench_rays.py writes them).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_rays.hpp"
#include "driver_args.hpp"
#include "geometry/vec.hpp"
#include "hitscan/hitscan.hpp"
#include "scenes.hpp"

using hitscan::Accel;
using hitscan::Vec3f;
namespace ht = hitscan::test;

namespace {

struct Args {
  std::string scene_path;
  std::size_t soup = 100000;
  std::size_t rays = 100000;
  int runs = 5;
  unsigned threads = 0;
  std::vector<std::string> structures;  // empty: all registered
  std::vector<std::pair<std::string, std::string>> ray_files;  // (name, path); empty: generated
  bool naive = false, json = false, list = false, packets = true;
};

// "bvh8@avx2": a structure with its kernel named (the wide BVHs); plain names use "auto".
hitscan::BuildOptions options_for(const std::string& name, unsigned threads, bool packets) {
  hitscan::BuildOptions o;
  const std::size_t at = name.find('@');
  o.structure = name.substr(0, at);
  if (at != std::string::npos) o.kernel = name.substr(at + 1);
  o.threads = threads;
  o.packets = packets;
  return o;
}

constexpr const char* usage_line =
    "[scene.ply] [--soup N] [--rays N] [--runs N] [--threads N] [--structures a,b] "
    "[--no-packets] [--naive] [--json] [--list] [--ray-file NAME=PATH]\n"
    "(a structure may name its kernel: bvh8@avx2)";

Args parse(int argc, char** argv) {
  driver::program = "hitscan_bench_trace";
  driver::usage_line = usage_line;
  Args a;
  for (driver::Flags f(argc, argv); f.next();) {
    if (f.is("--soup")) a.soup = std::size_t(f.integer(1, LONG_MAX));
    else if (f.is("--rays")) a.rays = std::size_t(f.integer(1, LONG_MAX));
    else if (f.is("--runs")) a.runs = int(f.integer(1));
    else if (f.is("--threads")) a.threads = unsigned(f.integer(0));
    else if (f.is("--structures")) {
      for (const std::string& name : driver::split(f.value(), ','))
        if (!name.empty()) a.structures.push_back(name);
    } else if (f.is("--ray-file")) a.ray_files.push_back(f.name_and_path());
    else if (f.is("--naive")) a.naive = true;
    else if (f.is("--no-packets")) a.packets = false;
    else if (f.is("--json")) a.json = true;
    else if (f.is("--list")) a.list = true;
    else if (f.is("-h") || f.is("--help")) driver::fail("help");
    else if (!f.arg().empty() && f.arg()[0] == '-') driver::fail("unknown option " + f.arg());
    else if (a.scene_path.empty()) a.scene_path = f.arg();
    else driver::fail("more than one scene given");
  }
  return a;
}

using driver::median;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}


using bench::make_ray_sets;
using bench::RaySet;


// One ray set from a "HSRAYS01" file: uint64 N, uint32 query (1 = occluded), uint32 0, then
// float32 origins [N][3], directions [N][3], tmin [N], tmax [N].
RaySet read_ray_file(const std::string& name, const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[8];
  std::uint64_t n = 0;
  std::uint32_t query = 0, reserved = 0;
  f.read(magic, 8);
  f.read(reinterpret_cast<char*>(&n), 8);
  f.read(reinterpret_cast<char*>(&query), 4);
  f.read(reinterpret_cast<char*>(&reserved), 4);
  if (!f || std::memcmp(magic, "HSRAYS01", 8) != 0 || n > (std::uint64_t(1) << 32))
    throw std::runtime_error(path + ": not a HSRAYS01 ray file");
  RaySet set{name, {}, query == 1};
  const auto read = [&](std::vector<float>& v, std::size_t count) {
    v.resize(count);
    f.read(reinterpret_cast<char*>(v.data()), std::streamsize(count * sizeof(float)));
    if (!f) throw std::runtime_error(path + ": truncated ray file");
  };
  read(set.rays.origins, 3 * n), read(set.rays.directions, 3 * n);
  read(set.rays.tmin, n), read(set.rays.tmax, n);
  return set;
}

}  // namespace

// The measured region, kept out of line under a C name so that bench/callgrind.sh can count
// exactly it (valgrind --toggle-collect=hitscan_bench_trace_region). Returns the hit count.
extern "C" __attribute__((noinline)) std::size_t hitscan_bench_trace_region(
    const Accel* accel, const hitscan::RayBatchView* rays, int any_hit, unsigned threads,
    float* t, std::int32_t* prim, std::uint8_t* occ) {
  return bench::trace_counting_hits(accel, rays, any_hit, threads, t, prim, occ);
}

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  if (args.list) {
    for (const std::string& name : hitscan::structures()) std::printf("%s\n", name.c_str());
    return 0;
  }
  try {
    // The soup's triangle size shrinks with the count so that a ray crosses a few layers.
    const float soup_size = std::min(0.5f, std::sqrt(30.0f / float(args.soup)));
    const ht::Scene scene = args.scene_path.empty() ? ht::random_soup(args.soup, 1, soup_size)
                                                    : ht::load_ply(args.scene_path);
    const std::string scene_name = args.scene_path.empty()
                                       ? "soup" + std::to_string(scene.face_count())
                                       : scene.name;
    const hitscan::Mesh mesh = scene.mesh();
    const bool large = mesh.triangle_count() > 20000;

    std::vector<std::string> names = args.structures;
    if (names.empty())
      for (const std::string& n : hitscan::structures())
        if (n != "naive" || args.naive || !large) names.push_back(n);

    std::vector<RaySet> sets;
    if (args.ray_files.empty()) sets = make_ray_sets(scene, args.rays);
    for (const auto& [name, path] : args.ray_files) sets.push_back(read_ray_file(name, path));
    if (!args.json) {
      std::printf("scene %s: %zu triangles, %zu vertices; median of %d runs, threads %u (0 = all)\n",
                  scene_name.c_str(), mesh.triangle_count(), mesh.vertices().size(), args.runs,
                  args.threads);
      std::printf("%-16s %10s %9s %6s", "structure", "build ms", "nodes", "depth");
      for (const RaySet& s : sets)
        std::printf(" %9s Mrays/s", (s.name + "[" + std::to_string(s.rays.size()) + "]").c_str());
      std::printf("\n");
    }

    std::vector<std::size_t> reference_hits;  // per ray set, from the first structure
    std::string reference_name;
    bool consistent = true;
    for (const std::string& name : names) {
      std::vector<double> build_times;
      for (int r = 0; r + 1 < args.runs; ++r) {
        const auto start = std::chrono::steady_clock::now();
        (void)Accel::build(mesh, options_for(name, args.threads, args.packets));
        build_times.push_back(seconds_since(start));
      }
      const auto start = std::chrono::steady_clock::now();
      const Accel accel = Accel::build(mesh, options_for(name, args.threads, args.packets));
      build_times.push_back(seconds_since(start));
      const hitscan::AccelStats stats = accel.stats();
      const double build_s = median(build_times);
      if (!args.json)
        std::printf("%-16s %10.2f %9zu %6zu", name.c_str(), build_s * 1e3, stats.nodes,
                    stats.depth);

      std::vector<std::size_t> hits_per_set;
      for (const RaySet& set : sets) {
        const hitscan::RayBatchView view = set.rays.view();
        std::vector<float> t(view.count);
        std::vector<std::int32_t> prim(view.count);
        std::vector<std::uint8_t> occ(view.count);
        std::vector<double> times;
        std::size_t hits = 0;
        for (int r = 0; r < args.runs; ++r) {
          const auto t_start = std::chrono::steady_clock::now();
          hits = hitscan_bench_trace_region(&accel, &view, set.any_hit, args.threads, t.data(),
                                            prim.data(), occ.data());
          times.push_back(seconds_since(t_start));
        }
        hits_per_set.push_back(hits);
        const double s = median(times);
        const double mrays = s > 0 ? double(view.count) / s * 1e-6 : 0.0;
        if (args.json) {
          std::printf(
              "{\"bench\": \"trace\", \"scene\": \"%s\", \"triangles\": %zu, \"structure\": "
              "\"%s\", \"build_s\": %.6g, \"nodes\": %zu, \"depth\": %zu, \"ray_type\": \"%s\", "
              "\"rays\": %zu, \"hits\": %zu, \"runs\": %d, \"threads\": %u, \"median_s\": %.6g, "
              "\"mrays_per_s\": %.6g}\n",
              scene_name.c_str(), mesh.triangle_count(), name.c_str(), build_s, stats.nodes,
              stats.depth, set.name.c_str(), view.count, hits, args.runs, args.threads, s, mrays);
        } else {
          std::printf(" %17.3f", mrays);
        }
      }
      if (!args.json) std::printf("\n");
      std::fflush(stdout);
      if (reference_hits.empty()) {
        reference_hits = hits_per_set;
        reference_name = name;
      } else if (hits_per_set != reference_hits) {
        consistent = false;
        std::fprintf(stderr, "error: %s and %s find different numbers of hits\n", name.c_str(),
                     reference_name.c_str());
      }
    }
    return consistent ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hitscan_bench_trace: %s\n", e.what());
    return 1;
  }
}
