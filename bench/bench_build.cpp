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
#include "bench_rays.hpp"
#include "driver_args.hpp"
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

constexpr const char* usage_line =
    "[scene.ply] [--soup N] [--runs N] [--threads 1,2] [--structure NAME] [--preset P] "
    "[--trace N] [--optimize-iterations N] [--json] [--write-embree-input DIR]";

Args parse(int argc, char** argv) {
  driver::program = "hitscan_bench_build";
  driver::usage_line = usage_line;
  Args a;
  for (driver::Flags f(argc, argv); f.next();) {
    if (f.is("--soup")) a.soup = std::size_t(f.integer(1, LONG_MAX));
    else if (f.is("--runs")) a.runs = int(f.integer(1));
    else if (f.is("--threads")) {
      a.threads.clear();
      for (long t : f.integers(0)) a.threads.push_back(unsigned(t));
    } else if (f.is("--structure")) a.structure = f.value();
    else if (f.is("--preset")) {
      a.preset = f.value();
      if (a.preset != "fast" && a.preset != "balanced" && a.preset != "best")
        driver::fail("--preset " + a.preset + "; expected fast, balanced or best");
    }
    else if (f.is("--trace")) a.trace = std::size_t(f.integer(0, LONG_MAX));
    else if (f.is("--optimize-iterations")) a.optimize_iterations = f.integer(0, LONG_MAX);
    else if (f.is("--json")) a.json = true;
    else if (f.is("--write-embree-input")) a.embree_dir = f.value();
    else if (f.is("-h") || f.is("--help")) driver::fail("help");
    else if (!f.arg().empty() && f.arg()[0] == '-') driver::fail("unknown option " + f.arg());
    else if (a.scene_path.empty()) a.scene_path = f.arg();
    else driver::fail("more than one scene given");
  }
  return a;
}

using driver::median;
using driver::seconds;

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

using bench::make_ray_sets;
using bench::RaySet;

}  // namespace

// The traced region, out of line under a C name for callgrind --toggle-collect. Returns hits.
extern "C" __attribute__((noinline)) std::size_t hitscan_bench_build_trace_region(
    const hitscan::Accel* accel, const hitscan::RayBatchView* rays, int any_hit,
    unsigned threads, float* t, std::int32_t* prim, std::uint8_t* occ) {
  return bench::trace_counting_hits(accel, rays, any_hit, threads, t, prim, occ);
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
          traced += ", \"" + set.name + "\": {\"rays\": " +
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
