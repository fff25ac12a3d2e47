// The GPU check of issue 10 in one program: cuda.bvh2 against the CPU structures, then its
// speed next to bvh8 on the CPU, printed as one table.
//
//   hitscan_gpu_check [--scenes DIR] [--width W --height H] [--runs N] [--quick] [--emulate]
//
// 1. Correctness: random soups (tests/cpp/scenes.hpp) against naive, and the shared scenes
//    in DIR (bunny, sibenik, crytek_sponza; those present) against bvh8, for every kernel
//    configuration (speculative or not x sorted or not x persistent or not): hit or miss must
//    agree, t within 1e-4 relative, a different primitive only at such a t (a tie); any hit
//    must equal "the reference found a hit". Exit status 1 on any disagreement.
// 2. Speed: the four ray kinds of docs/benchmarks.md, made here as python/hitscan/rays.py makes
//    them (default camera W x H, shadow rays to the same point light, cosine-weighted diffuse
//    rays from the primary hits, random rays in the box) but with this program's own random
//    numbers: MRays/s, median of N runs after a warm-up, of bvh8 on every CPU core through the
//    API, of each GPU configuration on rays already on the device (kernels, and the key pass
//    and sort where sorting), and of the default configuration through the API (host arrays
//    copied to the device and back).
// --quick: the agreement checks only. --emulate: no device; the GPU columns run the host
// traversal of the same header, one thread (a dry run of everything but the kernels).
// Exit status 3 (after saying why) when no CUDA device can be used and --emulate is not given.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/prim_ref.hpp"
#include "cuda/device_bvh2.hpp"
#include "layouts/gpu_bvh2.hpp"
#include "parallel/thread_pool.hpp"
#include "geometry/vec.hpp"
#include "hitscan/hitscan.hpp"
#include "scenes.hpp"
#include "traversal/batch.hpp"
#include "traversal/gpu_bvh2.hpp"

namespace ht = hitscan::test;
using hitscan::Accel;
using hitscan::BuildOptions;
using hitscan::RayBatchView;
using hitscan::Vec3f;

namespace {

struct Args {
  std::string scenes = HITSCAN_SHARED_SCENES_DIR;
  std::size_t width = 1024, height = 768;
  int runs = 5;
  bool quick = false;
  bool emulate = false;
};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

template <typename F>
double median_seconds(int runs, F&& f) {
  f();  // warm-up
  std::vector<double> t;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    f();
    t.push_back(seconds_since(start));
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

struct Config {
  const char* name;
  hitscan::cuda::TraceConfig trace;
};
const Config configs[] = {
    {"ww", {false, false, false}},       {"spec", {true, false, false}},
    {"ww+sort", {false, true, false}},   {"spec+sort", {true, true, false}},
    {"ww+pt", {false, false, true}},     {"spec+pt", {true, false, true}},
    {"ww+sort+pt", {false, true, true}}, {"spec+sort+pt", {true, true, true}},
};

BuildOptions gpu_options(const hitscan::cuda::TraceConfig& c) {
  BuildOptions o;
  o.structure = "cuda.bvh2";
  o.gpu_speculative = c.speculative;
  o.gpu_sort_rays = c.sort_rays;
  o.gpu_persistent = c.persistent;
  return o;
}

struct RaySet {
  std::string kind;
  ht::Rays rays;
  bool occluded = false;
};

struct Answers {
  std::vector<float> t, u, v;
  std::vector<std::int32_t> prim;
  std::vector<std::uint8_t> occ;
  explicit Answers(std::size_t n) : t(n), u(n), v(n), prim(n), occ(n) {}
  hitscan::HitBatchView view() { return {t.data(), prim.data(), u.data(), v.data()}; }
};

Answers run(const Accel& accel, const RaySet& s) {
  Answers a(s.rays.size());
  if (s.occluded) accel.occluded(s.rays.view(), a.occ.data());
  else accel.intersect(s.rays.view(), a.view());
  return a;
}

/// Disagreements of candidate with reference (hit/miss, t within 1e-4 relative, ids up to
/// ties; any hit exactly); ties counts different ids at an agreeing t.
std::size_t disagreements(const RaySet& s, const Answers& ref, const Answers& got, std::size_t& ties) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < s.rays.size(); ++i) {
    if (s.occluded) {
      bad += ref.occ[i] != got.occ[i];
      continue;
    }
    const bool rh = ref.prim[i] >= 0, gh = got.prim[i] >= 0;
    if (rh != gh) {
      ++bad;
      continue;
    }
    if (!rh) {
      bad += !(std::isinf(got.t[i]) && got.u[i] == 0.0f && got.v[i] == 0.0f);
      continue;
    }
    if (std::abs(got.t[i] - ref.t[i]) > 1e-4f * std::max(1.0f, std::abs(ref.t[i]))) {
      ++bad;
      continue;
    }
    if (got.prim[i] != ref.prim[i]) ++ties;
  }
  return bad;
}

// ---- The benchmark ray kinds (as python/hitscan/rays.py) ----------------------------------

struct Frame {
  Vec3f lo, hi;
  double centre[3], side;
};

Frame frame_of(const ht::Scene& scene) {
  Frame f;
  scene.bounds(f.lo, f.hi);
  f.side = 1e-30;
  for (int k = 0; k < 3; ++k) {
    f.centre[k] = (double(f.lo[k]) + double(f.hi[k])) / 2;
    f.side = std::max(f.side, double(f.hi[k]) - double(f.lo[k]));
  }
  return f;
}

void normalise(double v[3]) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int k = 0; k < 3; ++k) v[k] /= n;
}
void cross3(const double a[3], const double b[3], double out[3]) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

std::vector<RaySet> benchmark_rays(const ht::Scene& scene, const Accel& reference,
                                   std::size_t width, std::size_t height) {
  const Frame f = frame_of(scene);
  // Default camera: from centre + 1.5 side normalize(1, 1, 1.2) at the centre, 60 degrees, Y up.
  double dir[3] = {1, 1, 1.2}, eye[3], forward[3], right[3], up[3];
  normalise(dir);
  for (int k = 0; k < 3; ++k) eye[k] = f.centre[k] + 1.5 * f.side * dir[k], forward[k] = -dir[k];
  const double world_up[3] = {0, 1, 0};
  cross3(forward, world_up, right);
  normalise(right);
  cross3(right, forward, up);
  const double half_h = std::tan(M_PI / 6), half_w = half_h * double(width) / double(height);
  RaySet primary{"primary", {}, false};
  for (std::size_t y = 0; y < height; ++y)
    for (std::size_t x = 0; x < width; ++x) {
      const double sx = ((double(x) + 0.5) / double(width) * 2 - 1) * half_w;
      const double sy = (1 - (double(y) + 0.5) / double(height) * 2) * half_h;
      double d[3];
      for (int k = 0; k < 3; ++k) d[k] = forward[k] + sx * right[k] + sy * up[k];
      normalise(d);
      primary.rays.add({float(eye[0]), float(eye[1]), float(eye[2])},
                       {float(d[0]), float(d[1]), float(d[2])});
    }
  Answers hits = run(reference, primary);
  const double light[3] = {f.centre[0] + f.side * (0.3 * right[0]),
                           f.centre[1] + f.side * (1.0 + 0.3 * right[1]),
                           f.centre[2] + f.side * (0.3 * right[2])};
  RaySet shadow{"shadow", {}, true}, diffuse{"diffuse", {}, false}, random{"random", {}, false};
  ht::Rng rng(1);
  for (std::size_t i = 0; i < primary.rays.size(); ++i) {
    if (hits.prim[i] < 0) continue;
    const std::size_t face = std::size_t(hits.prim[i]);
    const Vec3f a = scene.corner(face, 0), b = scene.corner(face, 1), c = scene.corner(face, 2);
    const double u = hits.u[i], v = hits.v[i];
    double p[3], e1[3], e2[3], n[3];
    for (int k = 0; k < 3; ++k) {
      p[k] = (1 - u - v) * a[k] + u * b[k] + v * c[k];
      e1[k] = double(b[k]) - a[k];
      e2[k] = double(c[k]) - a[k];
    }
    cross3(e1, e2, n);
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(len > 0)) continue;
    const Vec3f d0 = primary.rays.direction(i);
    double facing = 0;
    for (int k = 0; k < 3; ++k) n[k] /= len, facing += n[k] * d0[k];
    if (facing > 0)
      for (double& x : n) x = -x;
    float start[3];
    for (int k = 0; k < 3; ++k) start[k] = float(p[k] + 1e-4 * f.side * n[k]);
    shadow.rays.add({start[0], start[1], start[2]},
                    {float(light[0] - start[0]), float(light[1] - start[1]), float(light[2] - start[2])},
                    0.0f, 1.0f - 1e-4f);
    // Cosine-weighted about n (Malley: a uniform point on the disc, lifted).
    double t[3], s[3];
    const double sign = n[2] >= 0 ? 1.0 : -1.0, aa = -1.0 / (sign + n[2]), bb = n[0] * n[1] * aa;
    t[0] = 1 + sign * n[0] * n[0] * aa, t[1] = sign * bb, t[2] = -sign * n[0];
    s[0] = bb, s[1] = sign + n[1] * n[1] * aa, s[2] = -n[1];
    const double u1 = rng.uniform(), u2 = rng.uniform(), r = std::sqrt(u1), phi = 2 * M_PI * u2;
    const double z = std::sqrt(std::max(0.0, 1 - u1));
    double d[3];
    for (int k = 0; k < 3; ++k) d[k] = r * std::cos(phi) * t[k] + r * std::sin(phi) * s[k] + z * n[k];
    diffuse.rays.add({start[0], start[1], start[2]}, {float(d[0]), float(d[1]), float(d[2])});
  }
  ht::Rng rr(2);
  for (std::size_t i = 0; i < width * height; ++i)
    random.rays.add(rr.in_box(f.lo, f.hi), rr.unit_vector());
  return {primary, shadow, diffuse, random};
}

// ---- cuda.bvh2 under test ------------------------------------------------------------------

namespace hc = hitscan::cuda;

/// cuda.bvh2 for one mesh, in every configuration: through the API (host arrays) and on rays
/// already on the device. With --emulate (a dry run where there is no device) both run the
/// host traversal of traversal/gpu_bvh2.hpp over the same layout instead, one thread, so that
/// everything but the kernels is exercised.
class GpuUnderTest {
 public:
  GpuUnderTest(const hitscan::Mesh& mesh, bool emulate) : emulate_(emulate) {
    const BuildOptions o;  // the tree cuda.bvh2 builds with the default options
    std::vector<hitscan::PrimRef> refs = hitscan::make_prim_refs(hitscan::triangle_boxes(mesh));
    const hitscan::Bvh2 tree = hitscan::build_binned_sah(
        refs, {o.bin_count, o.min_leaf_size, o.max_leaf_size, {o.traversal_cost, o.intersection_cost}, 0},
        hitscan::ThreadPool::global());
    layout_ = hitscan::flatten_gpu_bvh2(tree, hitscan::make_triangles(mesh));
    if (emulate_) return;
    device_ = std::make_unique<hc::DeviceBvh2>(layout_);
    for (const Config& c : configs) accels_.push_back(Accel::build(mesh, gpu_options(c.trace)));
  }
  std::string device_name() const { return emulate_ ? "none (--emulate: host traversal)" : device_->device_name(); }

  Answers api(const RaySet& s, std::size_t config) const {
    if (emulate_) return host(s, configs[config].trace);
    return run(accels_[config], s);
  }

  /// Uploads a ray set for device_run().
  void upload(const RaySet& s) {
    set_ = &s;
    if (emulate_) return;
    const std::size_t n = s.rays.size();
    rays_ = hc::DeviceBuffer(40 * n);
    out_ = hc::DeviceBuffer(16 * n);
    rays_.upload(s.rays.origins.data(), 12 * n, 0);
    rays_.upload(s.rays.directions.data(), 12 * n, 12 * n);
    rays_.upload(s.rays.tmin.data(), 4 * n, 24 * n);
    rays_.upload(s.rays.tmax.data(), 4 * n, 28 * n);
  }
  /// Traces the uploaded set; the results stay on the device until fetch().
  void device_run(std::size_t config) {
    const hc::TraceConfig& c = configs[config].trace;
    if (emulate_) {
      emulated_ = host(*set_, c);
      return;
    }
    const std::size_t n = set_->rays.size();
    const char* rb = static_cast<const char*>(rays_.data());
    const RayBatchView dr{reinterpret_cast<const float*>(rb), reinterpret_cast<const float*>(rb + 12 * n),
                          reinterpret_cast<const float*>(rb + 24 * n), 1,
                          reinterpret_cast<const float*>(rb + 28 * n), 1, n};
    char* ob = static_cast<char*>(out_.data());
    if (set_->occluded) {
      device_->occluded_device(dr, reinterpret_cast<std::uint8_t*>(ob), c);
    } else {
      const hitscan::HitBatchView dh{reinterpret_cast<float*>(ob), reinterpret_cast<std::int32_t*>(ob + 4 * n),
                                     reinterpret_cast<float*>(ob + 8 * n),
                                     reinterpret_cast<float*>(ob + 12 * n)};
      device_->intersect_device(dr, dh, c);
    }
  }
  Answers fetch() const {
    if (emulate_) return emulated_;
    const std::size_t n = set_->rays.size();
    Answers got(n);
    if (set_->occluded) {
      out_.download(got.occ.data(), n);
    } else {
      out_.download(got.t.data(), 4 * n, 0);
      out_.download(got.prim.data(), 4 * n, 4 * n);
      out_.download(got.u.data(), 4 * n, 8 * n);
      out_.download(got.v.data(), 4 * n, 12 * n);
    }
    return got;
  }

 private:
  Answers host(const RaySet& s, const hc::TraceConfig& c) const {
    Answers a(s.rays.size());
    const auto trace = [&]<typename Policy, bool Speculative>() {
      hitscan::trace_batch<Policy, hitscan::NoCounters>(
          s.rays.view(), 0, s.rays.size(), a.view(), a.occ.data(), nullptr,
          [&](hitscan::RayQuery& q, hitscan::NoCounters& counters) {
            hitscan::trace_gpu_bvh2_host<Policy, Speculative, true>(layout_, q, hitscan::LaneVote{},
                                                                    counters);
          });
    };
    if (s.occluded) c.speculative ? trace.template operator()<hitscan::AnyHit, true>()
                                  : trace.template operator()<hitscan::AnyHit, false>();
    else c.speculative ? trace.template operator()<hitscan::ClosestHit, true>()
                       : trace.template operator()<hitscan::ClosestHit, false>();
    return a;
  }

  bool emulate_;
  hitscan::GpuBvh2 layout_;
  std::unique_ptr<hc::DeviceBvh2> device_;
  std::vector<Accel> accels_;
  const RaySet* set_ = nullptr;
  hc::DeviceBuffer rays_, out_;
  Answers emulated_{0};
};

// ---- Checks --------------------------------------------------------------------------------

int failures = 0;

void check_configs(const std::string& label, const GpuUnderTest& gpu,
                   const std::vector<RaySet>& sets, const Accel& reference) {
  for (const RaySet& s : sets) {
    const Answers expected = run(reference, s);
    for (std::size_t k = 0; k < std::size(configs); ++k) {
      std::size_t ties = 0;
      const std::size_t bad = disagreements(s, expected, gpu.api(s, k), ties);
      if (bad) {
        ++failures;
        std::printf("FAIL %-28s %-8s %-13s %zu of %zu rays disagree\n", label.c_str(),
                    s.kind.c_str(), configs[k].name, bad, s.rays.size());
      }
    }
  }
  std::printf("checked %-28s %zu ray sets x %zu configurations\n", label.c_str(), sets.size(),
              std::size(configs));
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "hitscan_gpu_check: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--scenes") args.scenes = value();
    else if (a == "--width") args.width = std::stoul(value());
    else if (a == "--height") args.height = std::stoul(value());
    else if (a == "--runs") args.runs = std::stoi(value());
    else if (a == "--quick") args.quick = true;
    else if (a == "--emulate") args.emulate = true;
    else {
      std::fprintf(stderr, "usage: hitscan_gpu_check [--scenes DIR] [--width W] [--height H] "
                           "[--runs N] [--quick] [--emulate]\n");
      return 2;
    }
  }
  const std::string why = hitscan::cuda::unavailable_reason();
  if (!why.empty() && !args.emulate) {
    std::printf("hitscan_gpu_check: no GPU check possible: %s\n", why.c_str());
    return 3;
  }
  const auto start = std::chrono::steady_clock::now();

  // 1. Random soups against naive.
  for (std::size_t n : {1u, 100u, 3000u}) {
    for (std::uint64_t seed : {1u, 2u}) {
      const ht::Scene soup = ht::random_soup(n, seed);
      const hitscan::Mesh mesh = soup.mesh();
      ht::Rays rays = ht::random_rays(soup, 20000, seed + 10);
      rays.append(ht::rays_from_triangles(soup, 5000, seed + 20));
      const std::vector<RaySet> sets = {{"random", rays, false}, {"any", rays, true}};
      check_configs("soup " + std::to_string(n) + " seed " + std::to_string(seed),
                    GpuUnderTest(mesh, args.emulate), sets, Accel::build(mesh, {"naive"}));
    }
  }

  // 2. Shared scenes: agreement with bvh8, then speed.
  struct Row {
    std::string scene, kind;
    std::size_t rays;
    double cpu, gpu[std::size(configs)], api;
  };
  std::vector<Row> rows;
  std::string device;
  for (const char* file : {"bunny.ply", "sibenik.ply", "crytek_sponza.ply"}) {
    const std::string path = args.scenes + "/" + file;
    if (std::FILE* probe = std::fopen(path.c_str(), "rb")) std::fclose(probe);
    else {
      std::printf("skipped %s: not found in %s\n", file, args.scenes.c_str());
      continue;
    }
    const ht::Scene scene = ht::load_ply(path);
    const hitscan::Mesh mesh = scene.mesh();
    const Accel bvh8 = Accel::build(mesh, BuildOptions{});
    const std::vector<RaySet> sets = benchmark_rays(scene, bvh8, args.width, args.height);
    GpuUnderTest gpu(mesh, args.emulate);
    check_configs(file, gpu, sets, bvh8);
    if (args.quick) continue;
    device = gpu.device_name();
    for (const RaySet& s : sets) {
      const std::size_t n = s.rays.size();
      Row row{file, s.kind, n, 0, {}, 0};
      const Answers reference = run(bvh8, s);
      row.cpu = double(n) / median_seconds(args.runs, [&] { (void)run(bvh8, s); }) * 1e-6;
      row.api = double(n) / median_seconds(args.runs, [&] { (void)gpu.api(s, 1); }) * 1e-6;
      gpu.upload(s);
      for (std::size_t k = 0; k < std::size(configs); ++k) {
        row.gpu[k] = double(n) * 1e-6 / median_seconds(args.runs, [&] { gpu.device_run(k); });
        std::size_t ties = 0;
        if (const std::size_t bad = disagreements(s, reference, gpu.fetch(), ties)) {
          ++failures;
          std::printf("FAIL %-28s %-8s %-13s device path: %zu of %zu rays disagree\n", file,
                      s.kind.c_str(), configs[k].name, bad, n);
        }
      }
      rows.push_back(row);
    }
  }

  std::printf("\nMRays/s, median of %d runs; device %s; CPU bvh8 on %u threads. GPU columns: rays "
              "already on the device (ww: while-while, spec: speculative, sort: Morton sort "
              "first, pt: persistent threads); api: spec through Accel, host arrays copied.\n",
              args.runs, device.c_str(), hitscan::ThreadPool::global().max_threads());
  std::printf("%-18s %-8s %8s %9s", "scene", "kind", "rays", "bvh8 cpu");
  for (const Config& c : configs) std::printf(" %12s", c.name);
  std::printf(" %9s\n", "api");
  for (const Row& r : rows) {
    std::printf("%-18s %-8s %8zu %9.1f", r.scene.c_str(), r.kind.c_str(), r.rays, r.cpu);
    for (double g : r.gpu) std::printf(" %12.1f", g);
    std::printf(" %9.1f\n", r.api);
  }
  std::printf("%s in %.0f s\n", failures ? "FAILED" : "all checks passed", seconds_since(start));
  return failures ? 1 : 0;
}
