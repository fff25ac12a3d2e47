// hitscan_tinybvh_peer: tinybvh (Jacco Bikker's single-header library, ../shared/peers/tinybvh)
// timed on hitscan's benchmark rays, so that `hitscan bench --compare tinybvh` puts its fastest
// CPU layouts next to hitscan. tinybvh is driven through its public API only; its header is a
// peer's, found by bench/CMakeLists.txt (HITSCAN_TINYBVH_DIR) and never part of the library.
//
// Reads the mesh and ray sets of bench/peer_driver.hpp's formats and, for each layout (BVH4_CPU:
// SSE, 4-wide; BVH8_CPU: AVX2, 8-wide) and each build (hq: BuildHQ, spatial splits; plain:
// Build, binned SAH), builds from a flat triangle soup (3 vertices per triangle: the indexed
// BuildHQ of these layouts silently skips the spatial splits) and times, at each thread count T,
// the median of R runs after a warm-up of Intersect (closest hit) or IsOccluded, one ray at a
// time, split over T threads in chunks of 256 rays from an atomic counter, as the Embree 3
// driver and hitscan do. The build is timed (median of R after a warm-up) once per layout and
// build: tinybvh starts threads of its own above about 50k triangles, whatever T is.
//
// Units: tinybvh's Ray normalises the direction, so its t is a length: t / |d| is hitscan's
// parametric t, and tmax * |d| the length to pass in. It has no tmin (a hit needs t > 0): a ray
// with tmin > 0 starts at o + tmin * d instead, with tmax - tmin left (the benchmark's rays all
// have tmin 0: their secondary rays are offset from the surface instead). That moved origin is
// rounded to float, so a hit within about one ulp of tmin may differ from hitscan's answer.
//
// Output: one JSON object on stdout; with --hits DIR, each ray set's answers of the last timed
// run in DIR/NAME.MODE.hits, MODE being LAYOUT.BUILD (e.g. bvh8_cpu.hq).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "peer_driver.hpp"

// tinybvh's implementation is compiled here, its one translation unit.
#define TINYBVH_IMPLEMENTATION
#include "tiny_bvh.h"

namespace {

using peer::Answers;
using peer::fail;
using peer::json_string;
using peer::RaySet;

const std::vector<std::string> kLayouts{"bvh4_cpu", "bvh8_cpu"};
const std::vector<std::string> kBuilds{"hq", "plain"};

// The rays as tinybvh wants them, prepared once (not timed): origin moved to o + tmin * d,
// the length of d, and the length the ray may travel.
struct PreparedRays {
  std::vector<tinybvh::bvhvec3> origin, direction;
  std::vector<float> length, tmin, reach;
};

PreparedRays prepare(const RaySet& s) {
  PreparedRays p;
  p.origin.resize(s.n);
  p.direction.resize(s.n);
  p.length.resize(s.n);
  p.tmin = s.tmin;
  p.reach.resize(s.n);
  for (std::size_t i = 0; i < s.n; ++i) {
    const float* o = &s.org[3 * i];
    const float* d = &s.dir[3 * i];
    const float len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(len > 0.f) || !std::isfinite(len) || !std::isfinite(o[0] + o[1] + o[2]))
      fail(s.name + ": ray " + std::to_string(i) + " has origin (" + std::to_string(o[0]) + ", " +
           std::to_string(o[1]) + ", " + std::to_string(o[2]) + ") and direction (" +
           std::to_string(d[0]) + ", " + std::to_string(d[1]) + ", " + std::to_string(d[2]) +
           "); expected a finite origin and a finite, non-zero direction");
    const float t0 = s.tmin[i];
    if (!(t0 >= 0.f) || !std::isfinite(t0) || !(s.tmax[i] >= t0))
      fail(s.name + ": ray " + std::to_string(i) + " has tmin " + std::to_string(t0) +
           " and tmax " + std::to_string(s.tmax[i]) + "; expected 0 <= tmin <= tmax");
    p.origin[i] = tinybvh::bvhvec3(o[0] + t0 * d[0], o[1] + t0 * d[1], o[2] + t0 * d[2]);
    p.direction[i] = tinybvh::bvhvec3(d[0], d[1], d[2]);
    p.length[i] = len;
    // BVH_FAR is tinybvh's "no limit"; an infinite tmax is passed as that.
    p.reach[i] = std::min((s.tmax[i] - t0) * len, BVH_FAR);
  }
  return p;
}

// One layout built one way. Both layouts share the calls, not a base class with them.
template <class Bvh>
struct Built {
  std::unique_ptr<Bvh> bvh;

  static Built make(const std::vector<tinybvh::bvhvec4>& soup, bool hq) {
    Built b{std::make_unique<Bvh>()};
    const auto triangles = static_cast<std::uint32_t>(soup.size() / 3);
    if (hq)
      b.bvh->BuildHQ(soup.data(), triangles);
    else
      b.bvh->Build(soup.data(), triangles);
    return b;
  }

  void trace(const RaySet& s, const PreparedRays& p, Answers& a, std::size_t b,
             std::size_t e) const {
    for (std::size_t i = b; i < e; ++i) {
      tinybvh::Ray ray(p.origin[i], p.direction[i], p.reach[i]);
      if (s.occluded) {
        a.occluded[i] = bvh->IsOccluded(ray);
        continue;
      }
      bvh->Intersect(ray);
      const bool hit = ray.hit.t < p.reach[i];  // a miss leaves t at the reach
      a.prim[i] = hit ? static_cast<std::int32_t>(ray.hit.prim) : -1;
      a.t[i] = hit ? p.tmin[i] + ray.hit.t / p.length[i] : peer::kInf;
      a.u[i] = hit ? ray.hit.u : 0.f;
      a.v[i] = hit ? ray.hit.v : 0.f;
    }
  }
};

struct Timings {
  double build_seconds = 0;
  std::map<std::string, std::map<int, double>> trace_seconds;  // [set][threads]
};

template <class Bvh>
Timings measure(const std::vector<tinybvh::bvhvec4>& soup, bool hq, const std::vector<RaySet>& sets,
                const std::vector<PreparedRays>& prepared, const std::vector<int>& thread_counts,
                int repeat, const std::string& hits_dir, const std::string& mode) {
  Timings out;
  Built<Bvh> built;
  out.build_seconds = peer::median_seconds(repeat, [&] {
    built = Built<Bvh>{};  // free the previous one first, as a rebuild would
    built = Built<Bvh>::make(soup, hq);
  });
  for (std::size_t k = 0; k < sets.size(); ++k) {
    const RaySet& s = sets[k];
    Answers answers(s);
    for (int threads : thread_counts) {
      out.trace_seconds[s.name][threads] = peer::median_seconds(repeat, [&] {
        peer::parallel_chunks(s.n, threads, [&](std::size_t b, std::size_t e) {
          built.trace(s, prepared[k], answers, b, e);
        });
      });
    }
    if (!hits_dir.empty())
      peer::write_answers(hits_dir + "/" + s.name + "." + mode + ".hits", s, answers);
  }
  return out;
}

bool cpu_has_avx2_fma() {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}

void usage() {
  std::printf(
      "usage: hitscan_tinybvh_peer --mesh FILE --rays NAME=FILE [--rays NAME=FILE ...]\n"
      "                            [--threads 1,2] [--repeat 5] [--layouts bvh4_cpu,bvh8_cpu]\n"
      "                            [--builds hq,plain] [--hits DIR]\n"
      "       hitscan_tinybvh_peer --version\n"
      "Times tinybvh on the given rays; prints JSON on stdout (see the comments at the top of\n"
      "bench/tinybvh_peer.cpp and bench/peer_driver.hpp for what is timed and the file\n"
      "formats). --threads: thread counts (>= 1); --repeat: timed runs and builds after a\n"
      "warm-up (median); --layouts: BVH4_CPU (SSE) and/or BVH8_CPU (AVX2, FMA); --builds: hq\n"
      "(BuildHQ, spatial splits) and/or plain (Build); --hits DIR: write each ray set's\n"
      "answers to DIR/NAME.LAYOUT.BUILD.hits.\n");
}

}  // namespace

int main(int argc, char** argv) {
  peer::program = "hitscan_tinybvh_peer";
  std::vector<std::string> layouts = kLayouts, builds = kBuilds;
  const peer::PeerArgs args = peer::parse_peer_args(argc, argv, usage, [&](peer::Flags& f) {
    if (f.is("--layouts")) layouts = peer::names_from(f.value(), "--layouts", kLayouts);
    else if (f.is("--builds")) builds = peer::names_from(f.value(), "--builds", kBuilds);
    else return false;
    return true;
  });
  const bool avx2 = cpu_has_avx2_fma();
  char tinybvh_version[32];
  std::snprintf(tinybvh_version, sizeof tinybvh_version, "%d.%d.%d", TINY_BVH_VERSION_MAJOR,
                TINY_BVH_VERSION_MINOR, TINY_BVH_VERSION_SUB);
  const std::string about = "\"tinybvh_version\": " + json_string(tinybvh_version) +
                            ", \"cpu_avx2_fma\": " + (avx2 ? "true" : "false");
  if (args.version) {
    std::printf("{\"peer\": \"tinybvh\", %s}\n", about.c_str());
    return 0;
  }
  // Without AVX2 and FMA, BVH8_CPU compiles but aborts when traced.
  if (!avx2 && std::find(layouts.begin(), layouts.end(), "bvh8_cpu") != layouts.end())
    fail("--layouts bvh8_cpu needs a CPU with AVX2 and FMA; this one lacks them");

  const peer::MeshData mesh = peer::read_mesh(args.mesh_path);
  if (mesh.face_count == 0) fail(args.mesh_path + ": no triangles; tinybvh needs at least one");
  std::vector<tinybvh::bvhvec4> soup(3 * mesh.face_count);
  for (std::size_t i = 0; i < soup.size(); ++i) {
    const float* v = &mesh.vertices[3 * static_cast<std::size_t>(mesh.faces[i])];
    soup[i] = tinybvh::bvhvec4(v[0], v[1], v[2], 0.f);
  }
  std::vector<RaySet> sets;
  std::vector<PreparedRays> prepared;
  for (const auto& [name, path] : args.ray_paths) {
    sets.push_back(peer::read_rays(name, path));
    prepared.push_back(prepare(sets.back()));
  }

  std::string modes_json;
  for (const auto& layout : layouts) {
    for (const auto& build : builds) {
      const std::string mode = layout + "." + build;
      const bool hq = build == "hq";
      const Timings t = layout == "bvh4_cpu"
                            ? measure<tinybvh::BVH4_CPU>(soup, hq, sets, prepared,
                                                         args.thread_counts, args.repeat,
                                                         args.hits_dir, mode)
                            : measure<tinybvh::BVH8_CPU>(soup, hq, sets, prepared,
                                                         args.thread_counts, args.repeat,
                                                         args.hits_dir, mode);
      modes_json += (modes_json.empty() ? "" : ", ") + json_string(mode) +
                    ": {\"layout\": " + json_string(layout) +
                    ", \"build\": " + json_string(hq ? "BuildHQ" : "Build") +
                    ", \"build_seconds\": " + peer::json_number(t.build_seconds) +
                    ", \"seconds\": {";
      for (std::size_t k = 0; k < sets.size(); ++k)
        modes_json += (k ? ", " : "") + json_string(sets[k].name) + ": " +
                      peer::json_per_thread(t.trace_seconds.at(sets[k].name));
      modes_json += "}}";
    }
  }

  std::string out = "{\"peer\": \"tinybvh\", " + about +
                    ", \"input\": \"triangle soup (3 vertices per triangle)\""
                    ", \"build_threads\": \"tinybvh's own, above about 50k triangles\""
                    ", \"chunk_rays\": " +
                    std::to_string(peer::kChunk) + ", \"repeat\": " + std::to_string(args.repeat) +
                    ", \"triangles\": " + std::to_string(mesh.face_count) +
                    ", \"threads\": " + peer::json_int_list(args.thread_counts) + ", \"rays\": {";
  for (std::size_t k = 0; k < sets.size(); ++k)
    out += (k ? ", " : "") + json_string(sets[k].name) +
           ": {\"rays\": " + std::to_string(sets[k].n) +
           ", \"query\": " + json_string(sets[k].occluded ? "occluded" : "intersect") + "}";
  out += "}, \"modes\": {" + modes_json + "}}";
  std::printf("%s\n", out.c_str());
  return 0;
}
