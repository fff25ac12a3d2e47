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

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "hitscan_bench_trace: %s\nusage: hitscan_bench_trace [scene.ply] [--soup N] "
               "[--rays N] [--runs N] [--threads N] [--structures a,b] [--no-packets] [--naive] "
               "[--json] [--list] [--ray-file NAME=PATH]\n(a structure may name its kernel: bvh8@avx2)\n",
               why);
  std::exit(2);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(("missing value after " + s).c_str());
      return argv[++i];
    };
    auto number = [&]() -> unsigned long {
      const std::string v = value();
      char* end = nullptr;
      const unsigned long n = std::strtoul(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0') usage((s + " expects a number, got '" + v + "'").c_str());
      return n;
    };
    if (s == "--soup") a.soup = number();
    else if (s == "--rays") a.rays = number();
    else if (s == "--runs") a.runs = std::max(1, int(number()));
    else if (s == "--threads") a.threads = unsigned(number());
    else if (s == "--structures") {
      std::stringstream list(value());
      for (std::string name; std::getline(list, name, ',');)
        if (!name.empty()) a.structures.push_back(name);
    } else if (s == "--ray-file") {
      const std::string v = value();
      const std::size_t eq = v.find('=');
      if (eq == std::string::npos || eq == 0) usage("--ray-file expects NAME=PATH");
      a.ray_files.emplace_back(v.substr(0, eq), v.substr(eq + 1));
    } else if (s == "--naive") a.naive = true;
    else if (s == "--no-packets") a.packets = false;
    else if (s == "--json") a.json = true;
    else if (s == "--list") a.list = true;
    else if (s == "-h" || s == "--help") usage("help");
    else if (!s.empty() && s[0] == '-') usage(("unknown option " + s).c_str());
    else if (a.scene_path.empty()) a.scene_path = s;
    else usage("more than one scene given");
  }
  if (a.soup == 0 || a.rays == 0) usage("--soup and --rays must be positive");
  return a;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct RaySet {
  std::string name;
  ht::Rays rays;
  bool any_hit;  // occluded() instead of intersect()
};

std::vector<RaySet> make_ray_sets(const ht::Scene& scene, std::size_t n) {
  std::vector<RaySet> sets;
  const auto side = static_cast<std::size_t>(std::max(1.0, std::sqrt(double(n))));
  sets.push_back({"primary", ht::primary_rays(scene, side, side), false});
  ht::Rays random = ht::random_rays(scene, n, 11);
  std::fill(random.tmin.begin(), random.tmin.end(), 0.0f);  // plain (0, inf) rays
  std::fill(random.tmax.begin(), random.tmax.end(), ht::inf);
  sets.push_back({"random", std::move(random), false});
  // Shadow rays: surface points towards a light above the scene's box, segment (1e-4, 1).
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f light = (lo + hi) * 0.5f + Vec3f{0.1f, 0.6f, 0.2f} * std::max(hi.y - lo.y, 1e-3f);
  const ht::Rays from = ht::rays_from_triangles(scene, n, 12);
  ht::Rays shadow;
  for (std::size_t i = 0; i < from.size(); ++i) {
    const Vec3f o = from.origin(i), d = light - o;
    if (d.x == 0 && d.y == 0 && d.z == 0) continue;
    shadow.add(o, d, 1e-4f, 1.0f);
  }
  sets.push_back({"shadow", std::move(shadow), true});
  return sets;
}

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
  std::size_t hits = 0;
  if (any_hit) {
    accel->occluded(*rays, occ, {threads});
    for (std::size_t i = 0; i < rays->count; ++i) hits += occ[i];
  } else {
    accel->intersect(*rays, {t, prim, nullptr, nullptr}, {threads});
    for (std::size_t i = 0; i < rays->count; ++i) hits += prim[i] != hitscan::invalid_prim;
  }
  return hits;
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
