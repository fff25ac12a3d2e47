// Build time of a structure from triangles, per phase, median of N runs: where the default
// build's time goes, and its figures next to Embree 3's (bench/build_vs_embree.sh runs both
// side by side).
//
//   hitscan_bench_build [scene.ply] [--soup N] [--runs N] [--threads 1,2] [--json]
//                       [--structure NAME] [--preset fast|balanced|best] [--trace N]
//                       [--optimize-iterations N] [--write-embree-input DIR]
//
// Times, at each thread count: the whole Accel::build of the structure (the figure a user
// sees, and the one compared with Embree), then the default pipeline's phases one by one:
// prim refs from the mesh, the binned SAH tree, its reinsertion, the triangles in mesh order
// and the collapse to bvh8. Also prints the SAH cost after each tree phase, so a faster build
// is never read without its tree. --preset builds with BuildOptions::fast/balanced/best (the
// phase columns stay the default pipeline's). --trace N then traces N primary, random and
// shadow rays (bench_trace's generators) once per thread count through
// hitscan_bench_build_trace_region, which callgrind can count alone (bench/preset_cost.sh).
// --write-embree-input DIR writes the mesh (and one ray, which the peer requires) in the
// files bench/embree3_peer.cpp reads, then exits.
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

#include "builders/binned_sah.hpp"
#include "geometry/vec.hpp"
#include "builders/collapse.hpp"
#include "builders/prim_ref.hpp"
#include "hitscan/hitscan.hpp"
#include "metrics/tree_quality.hpp"
#include "optimize/reinsertion.hpp"
#include "parallel/thread_pool.hpp"
#include "scenes.hpp"

namespace ht = hitscan::test;
using hitscan::BuildOptions;
using hitscan::Vec3f;

namespace {

struct Args {
  std::string scene_path, embree_dir, structure = "bvh8", preset;
  std::size_t soup = 200000, trace = 0;
  long optimize_iterations = -1;  // -1: the preset's
  int runs = 5;
  std::vector<unsigned> threads{1, 2};
  bool json = false;
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "hitscan_bench_build: %s\nusage: hitscan_bench_build [scene.ply] [--soup N] "
               "[--runs N] [--threads 1,2] [--structure NAME] [--preset P] [--trace N] "
               "[--optimize-iterations N] [--json] "
               "[--write-embree-input DIR]\n",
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
    auto number = [&](const std::string& v) -> unsigned long {
      char* end = nullptr;
      const unsigned long n = std::strtoul(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0') usage((s + " expects a number, got '" + v + "'").c_str());
      return n;
    };
    if (s == "--soup") a.soup = number(value());
    else if (s == "--runs") a.runs = std::max(1, int(number(value())));
    else if (s == "--threads") {
      a.threads.clear();
      std::stringstream list(value());
      for (std::string t; std::getline(list, t, ',');) a.threads.push_back(unsigned(number(t)));
    } else if (s == "--structure") a.structure = value();
    else if (s == "--preset") {
      a.preset = value();
      if (a.preset != "fast" && a.preset != "balanced" && a.preset != "best")
        usage("--preset expects fast, balanced or best");
    } else if (s == "--trace") a.trace = number(value());
    else if (s == "--optimize-iterations") a.optimize_iterations = long(number(value()));
    else if (s == "--json") a.json = true;
    else if (s == "--write-embree-input") a.embree_dir = value();
    else if (s == "-h" || s == "--help") usage("help");
    else if (!s.empty() && s[0] == '-') usage(("unknown option " + s).c_str());
    else if (a.scene_path.empty()) a.scene_path = s;
    else usage("more than one scene given");
  }
  if (a.threads.empty()) usage("--threads needs at least one count");
  return a;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

template <typename F>
double seconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The mesh as "HSMESH01" and one ray as "HSRAYS01" (formats in bench/embree3_peer.cpp).
void write_embree_input(const ht::Scene& scene, const std::string& dir) {
  std::ofstream m(dir + "/mesh.bin", std::ios::binary);
  const std::uint64_t v = scene.vertex_count(), f = scene.face_count();
  m.write("HSMESH01", 8);
  m.write(reinterpret_cast<const char*>(&v), 8);
  m.write(reinterpret_cast<const char*>(&f), 8);
  m.write(reinterpret_cast<const char*>(scene.vertices.data()), std::streamsize(12 * v));
  m.write(reinterpret_cast<const char*>(scene.faces.data()), std::streamsize(12 * f));
  std::ofstream r(dir + "/one.rays", std::ios::binary);
  const std::uint64_t n = 1;
  const std::uint32_t query = 0, reserved = 0;
  const float o[3] = {0, 0, 0}, d[3] = {0, 0, 1}, tmin = 0, tmax = INFINITY;
  r.write("HSRAYS01", 8);
  r.write(reinterpret_cast<const char*>(&n), 8);
  r.write(reinterpret_cast<const char*>(&query), 4);
  r.write(reinterpret_cast<const char*>(&reserved), 4);
  r.write(reinterpret_cast<const char*>(o), 12), r.write(reinterpret_cast<const char*>(d), 12);
  r.write(reinterpret_cast<const char*>(&tmin), 4), r.write(reinterpret_cast<const char*>(&tmax), 4);
  if (!m || !r) throw std::runtime_error("cannot write " + dir + "/mesh.bin or one.rays");
}

struct Phases {
  std::vector<double> total, refs, binned, reinsertion, triangles, collapse;
  double sah_binned = 0, sah_optimized = 0, sah_wide = 0;
  std::uint32_t batches = 0;  // of reinsertion
};

// The default pipeline of the registry (bvh8 <- bvh2.optimized <- bvh2.binned), phase by
// phase, with the options a default BuildOptions gives.
void time_phases(const hitscan::Mesh& mesh, const BuildOptions& o, Phases& p) {
  using namespace hitscan;
  ThreadPool& pool = ThreadPool::global();
  const SahCosts costs{o.traversal_cost, o.intersection_cost};
  std::vector<PrimRef> refs;
  p.refs.push_back(seconds([&] { refs = make_prim_refs(mesh); }));
  Bvh2 binned, optimized;
  p.binned.push_back(seconds([&] {
    binned = build_binned_sah(refs, {o.bin_count, o.min_leaf_size, o.max_leaf_size, costs,
                                     o.threads},
                              pool);
  }));
  ReinsertionConfig rc;
  rc.max_iterations = o.optimize_iterations;
  rc.time_budget_seconds = o.optimize_seconds;
  rc.costs = costs;
  rc.threads = o.threads;
  ReinsertionReport report;
  p.reinsertion.push_back(
      seconds([&] { optimized = optimize_reinsertion(binned, rc, pool, &report); }));
  p.batches = report.iterations;
  std::vector<Triangle> tris;
  p.triangles.push_back(seconds([&] { tris = make_triangles(mesh); }));
  BvhN<8> wide;
  p.collapse.push_back(seconds([&] { wide = collapse_to_wide<8>(optimized, tris, o.max_leaf_size); }));
  p.sah_binned = sah_cost(binned, costs);
  p.sah_optimized = sah_cost(optimized, costs);
  p.sah_wide = wide_quality(wide, costs).sah_cost;
}

BuildOptions options_for(const Args& a, unsigned threads) {
  BuildOptions o = a.preset == "fast"   ? BuildOptions::fast()
                   : a.preset == "best" ? BuildOptions::best()
                                        : BuildOptions::balanced();
  if (a.preset.empty()) o.structure = a.structure;
  if (a.optimize_iterations >= 0) o.optimize_iterations = std::uint32_t(a.optimize_iterations);
  o.threads = threads;
  return o;
}

struct RaySet {
  const char* name;
  ht::Rays rays;
  bool any_hit;
};

// bench_trace's three generated kinds: camera, random, surface points to a light.
std::vector<RaySet> make_ray_sets(const ht::Scene& scene, std::size_t n) {
  std::vector<RaySet> sets;
  const auto side = static_cast<std::size_t>(std::max(1.0, std::sqrt(double(n))));
  sets.push_back({"primary", ht::primary_rays(scene, side, side), false});
  ht::Rays random = ht::random_rays(scene, n, 11);
  std::fill(random.tmin.begin(), random.tmin.end(), 0.0f);
  std::fill(random.tmax.begin(), random.tmax.end(), ht::inf);
  sets.push_back({"random", std::move(random), false});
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

}  // namespace

// The traced region, out of line under a C name for callgrind --toggle-collect. Returns hits.
extern "C" __attribute__((noinline)) std::size_t hitscan_bench_build_trace_region(
    const hitscan::Accel* accel, const hitscan::RayBatchView* rays, int any_hit,
    unsigned threads, float* t, std::int32_t* prim, std::uint8_t* occ) {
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
  try {
    const float soup_size = std::min(0.5f, std::sqrt(30.0f / float(args.soup)));
    const ht::Scene scene = args.scene_path.empty() ? ht::random_soup(args.soup, 1, soup_size)
                                                    : ht::load_ply(args.scene_path);
    const std::string name =
        args.scene_path.empty() ? "soup" + std::to_string(scene.face_count()) : scene.name;
    if (!args.embree_dir.empty()) {
      write_embree_input(scene, args.embree_dir);
      return 0;
    }
    const hitscan::Mesh mesh = scene.mesh();
    const double mtri = double(mesh.triangle_count()) * 1e-6;
    if (!args.json)
      std::printf("scene %s: %zu triangles; %s, median of %d runs after a warm-up\n"
                  "(phases: the default bvh8 <- bvh2.optimized <- bvh2.binned, one by one)\n"
                  "%7s %9s %8s | %7s %7s %7s %7s %8s | SAH binned / optimized / bvh8\n",
                  name.c_str(), mesh.triangle_count(),
                  (args.preset.empty() ? args.structure : "preset " + args.preset).c_str(), args.runs,
                  "threads", "build ms", "Mtri/s", "refs ms", "binned", "reins", "tris", "collapse");
    for (unsigned threads : args.threads) {
      const BuildOptions o = options_for(args, threads);
      BuildOptions defaults;
      defaults.threads = threads;
      defaults.optimize_iterations = o.optimize_iterations;
      (void)hitscan::Accel::build(mesh, o);  // warm-up: pool threads, allocator
      Phases p;
      for (int r = 0; r < args.runs; ++r) {
        p.total.push_back(seconds([&] { (void)hitscan::Accel::build(mesh, o); }));
        time_phases(mesh, defaults, p);
      }
      std::string traced;  // JSON members of the traced kinds
      if (args.trace) {
        const hitscan::Accel accel = hitscan::Accel::build(mesh, o);
        const hitscan::AccelStats st = accel.stats();
        traced = ", \"sah_structure\": " + std::to_string(st.sah_cost);
        for (const RaySet& set : make_ray_sets(scene, args.trace)) {
          const hitscan::RayBatchView view = set.rays.view();
          std::vector<float> t(view.count);
          std::vector<std::int32_t> prim(view.count);
          std::vector<std::uint8_t> occ(view.count);
          std::size_t hits = 0;
          const double s = seconds([&] {
            hits = hitscan_bench_build_trace_region(&accel, &view, set.any_hit, threads,
                                                    t.data(), prim.data(), occ.data());
          });
          traced += ", \"" + std::string(set.name) + "\": {\"rays\": " +
                    std::to_string(view.count) + ", \"hits\": " + std::to_string(hits) +
                    ", \"mrays_per_s\": " + std::to_string(double(view.count) / s * 1e-6) + "}";
        }
      }
      const double total = median(p.total);
      if (args.json) {
        std::printf(
            "{\"bench\": \"build\", \"scene\": \"%s\", \"triangles\": %zu, \"structure\": "
            "\"%s\", \"threads\": %u, \"runs\": %d, \"build_s\": %.6g, \"mtri_per_s\": %.6g, "
            "\"phases_s\": {\"prim_refs\": %.6g, \"binned\": %.6g, \"reinsertion\": %.6g, "
            "\"triangles\": %.6g, \"collapse\": %.6g}, \"sah\": {\"binned\": %.6g, "
            "\"optimized\": %.6g, \"bvh8\": %.6g}, \"reinsertion_batches\": %u%s}\n",
            name.c_str(), mesh.triangle_count(), args.structure.c_str(), threads, args.runs,
            total, mtri / total, median(p.refs), median(p.binned), median(p.reinsertion),
            median(p.triangles), median(p.collapse), p.sah_binned, p.sah_optimized, p.sah_wide,
            p.batches, traced.c_str());
      } else {
        std::printf("%7u %9.1f %8.2f | %7.1f %7.1f %7.1f %7.1f %8.1f | %.2f / %.2f / %.2f"
                    " (%u batches)\n",
                    threads, total * 1e3, mtri / total, median(p.refs) * 1e3,
                    median(p.binned) * 1e3, median(p.reinsertion) * 1e3,
                    median(p.triangles) * 1e3, median(p.collapse) * 1e3, p.sah_binned,
                    p.sah_optimized, p.sah_wide, p.batches);
        if (!traced.empty()) std::printf("        traced: {%s}\n", traced.c_str() + 2);
      }
      std::fflush(stdout);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hitscan_bench_build: %s\n", e.what());
    return 1;
  }
}
