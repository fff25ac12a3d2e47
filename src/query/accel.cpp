// Accel: owns the validated mesh and the chosen structure, and spreads batch queries over the
// thread pool in chunks of rays (dynamic scheduling: rays cost very different amounts).
#include "hitscan/accel.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <mutex>
#include <new>
#include <vector>

#include "geometry/aabb.hpp"
#include "geometry/closest_point.hpp"
#include "geometry/vec.hpp"
#include "parallel/interrupt.hpp"
#include "hitscan/version.hpp"
#include "query/all_hits.hpp"
#include "query/archive.hpp"
#include "query/batch_run.hpp"
#include "query/memory_check.hpp"
#include "query/point_queries.hpp"
#include "query/structure.hpp"
#include "simd/cpu.hpp"
#include "query/validate_input.hpp"

namespace hitscan {

struct Accel::Impl {
  Mesh mesh;
  BuildOptions options;  // as built, without the caller's interrupt: update() rebuilds with them
  std::unique_ptr<Structure> structure;
  AccelStats stats;
  double build_box_per_surface = 1;  // box_per_surface() of the mesh the tree was built on
  std::string metadata;              // what a loaded Accel was saved with
  // EPO is computed on the first stats() call that finishes. Not std::call_once: an
  // interrupted call throws out of it, and libstdc++'s call_once then hangs the next caller
  // (GCC bug 66146; seen under ThreadSanitizer).
  std::mutex quality_mutex;
  bool quality_done = false;  // guarded by quality_mutex
  // Built by the first point query.
  std::mutex points_mutex;
  std::unique_ptr<PointQueries> points;  // guarded by points_mutex until set

  const PointQueries& point_queries() {
    const std::lock_guard<std::mutex> lock(points_mutex);
    if (!points) points = std::make_unique<PointQueries>(mesh, ThreadPool::global());
    return *points;
  }
  /// update(): the vertices moved. The point queries' tree and the quality figures were of
  /// the old ones.
  void set_mesh(const Mesh& moved) {
    mesh = moved;
    {
      const std::lock_guard<std::mutex> lock(points_mutex);
      points.reset();
    }
    const std::lock_guard<std::mutex> lock(quality_mutex);
    quality_done = false;
  }
};

Accel::Accel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
const Structure& accel_structure(const Accel& accel) { return *accel.impl_->structure; }
Accel::Accel(Accel&&) noexcept = default;
Accel& Accel::operator=(Accel&&) noexcept = default;
Accel::~Accel() = default;

namespace {

/// The scene box's area over the triangles' total area (1 when that is 0). The SAH cost is
/// relative to the box: times this it is per unit of surface, which rigid motion and uniform
/// scaling leave alone and triangles flying apart raise (their leaves' boxes grow, their
/// areas do not), while the cost relative to the box would fall as the box grows.
double box_per_surface(const Mesh& mesh) {
  const auto verts = mesh.vertices();
  double area = 0;
  for (const auto& f : mesh.faces()) {
    const Vec3d a = to_double(verts[f[0]]), b = to_double(verts[f[1]]), c = to_double(verts[f[2]]);
    area += 0.5 * length(cross(b - a, c - a));
  }
  const Aabb box{mesh.bounds_min(), mesh.bounds_max()};
  return area > 0 ? double(box.half_area()) * 2.0 / area : 1.0;
}

/// The figures of a structure over mesh that do not depend on how it came to be.
AccelStats figures(const Structure& structure, const Mesh& mesh, const BuildOptions& options) {
  AccelStats s;
  s.structure = options.structure;
  s.triangles = mesh.triangle_count();
  s.traversal_cost = options.traversal_cost;
  s.intersection_cost = options.intersection_cost;
  structure.fill_stats(s);
  return s;
}

/// The figures of a tree built earlier and refitted or loaded since: its build's figures, and
/// its growth since then.
AccelStats figures_since_build(const Structure& structure, const Mesh& mesh,
                               const BuildOptions& options, double build_seconds,
                               double build_sah_cost, std::size_t refits,
                               double build_box_per_surface) {
  AccelStats s = figures(structure, mesh, options);
  s.build_seconds = build_seconds;
  s.build_sah_cost = build_sah_cost;
  s.refits = refits;
  s.sah_growth = s.sah_cost * box_per_surface(mesh) / (build_sah_cost * build_box_per_surface);
  return s;
}

/// The structure options name over mesh, with its figures (build time included).
std::unique_ptr<Structure> build_structure(const Mesh& mesh, const BuildOptions& options,
                                           AccelStats& s) {
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<Structure> structure;
  const std::size_t triangles = mesh.triangle_count();
  for (const auto& entry : registry()) {
    if (entry.name != options.structure) continue;
    check_build_memory(entry.name, triangles, entry.peak_bytes_per_triangle);
    try {
      structure = entry.build(mesh, options, ThreadPool::global());
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(entry.name, triangles, entry.peak_bytes_per_triangle);
    }
  }
  const auto stop = std::chrono::steady_clock::now();
  s = figures(*structure, mesh, options);
  s.build_seconds = std::chrono::duration<double>(stop - start).count();
  s.build_sah_cost = s.sah_cost;
  s.sah_growth = 1;
  return structure;
}

}  // namespace

Accel Accel::build(Mesh mesh, const BuildOptions& options) {
  validate_build_options(options, "build()");
  auto impl = std::make_unique<Impl>();
  impl->mesh = std::move(mesh);
  impl->options = options;
  impl->options.interrupt = nullptr;
  impl->structure = build_structure(impl->mesh, options, impl->stats);
  impl->build_box_per_surface = box_per_surface(impl->mesh);
  return Accel(std::move(impl));
}

UpdateReport Accel::update(Mesh mesh, const UpdateOptions& options) {
  const char* where = "update()";
  const auto start = std::chrono::steady_clock::now();
  if (!(options.max_sah_growth >= 1.0))
    throw Error(ErrorCode::invalid_option, std::string(where) + ": max_sah_growth = " +
                                               format_number(options.max_sah_growth) +
                                               "; expected a number >= 1");
  const auto faces = impl_->mesh.faces(), new_faces = mesh.faces();
  if (new_faces.size() != faces.size() || mesh.vertices().size() != impl_->mesh.vertices().size())
    throw Error(ErrorCode::invalid_shape,
                std::string(where) + ": the mesh has " + std::to_string(mesh.vertices().size()) +
                    " vertices and " + std::to_string(new_faces.size()) +
                    " faces; expected the build's " + std::to_string(impl_->mesh.vertices().size()) +
                    " and " + std::to_string(faces.size()) + " (moved vertices, the same faces)");
  for (std::size_t f = 0; f < faces.size(); ++f)
    if (new_faces[f] != faces[f])
      throw Error(ErrorCode::invalid_shape, std::string(where) + ": faces[" + std::to_string(f) +
                                                "] differs from the build's; expected the same "
                                                "faces (a new mesh needs a new build)");
  UpdateReport report;
  ThreadPool& pool = ThreadPool::global();
  Impl& impl = *impl_;
  const double build_cost = impl.stats.build_sah_cost;
  if (options.rebuild != Rebuild::always && impl.structure->refit(mesh, pool, options.threads)) {
    // The tree now answers for the new vertices: from here on the Accel holds them.
    impl.set_mesh(mesh);
    impl.stats = figures_since_build(*impl.structure, mesh, impl.options, impl.stats.build_seconds,
                                     build_cost, impl.stats.refits + 1, impl.build_box_per_surface);
    report.refitted = true;
    report.refit_sah_cost = impl.stats.sah_cost;
    report.refit_sah_growth = impl.stats.sah_growth;
  }
  const bool degraded = report.refitted && options.rebuild == Rebuild::automatic &&
                        report.refit_sah_growth > options.max_sah_growth;
  if (!report.refitted || degraded) {
    BuildOptions build = impl.options;
    build.threads = options.threads;
    build.interrupt = options.interrupt;
    AccelStats s;
    std::unique_ptr<Structure> structure = build_structure(mesh, build, s);
    impl.structure = std::move(structure);
    impl.stats = s;
    impl.build_box_per_surface = box_per_surface(mesh);
    impl.set_mesh(mesh);
    report.rebuilt = true;
  }
  report.sah_cost = impl.stats.sah_cost;
  report.build_sah_cost = impl.stats.build_sah_cost;
  report.sah_growth = impl.stats.sah_growth;
  report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

// ---- Saved scenes ---------------------------------------------------------------------------

namespace {

// The header: magic, format version, payload size and payload checksum; the payload follows.
constexpr char scene_magic[8] = {'h', 'i', 't', 's', 'c', 'a', 'n', '\x1a'};
constexpr std::uint32_t scene_format = 1;
constexpr std::size_t header_bytes = 32;

void put_options(ByteWriter& out, const BuildOptions& o) {
  out.put_string(o.structure);
  out.put(std::uint32_t(o.threads));
  out.put(o.max_leaf_size), out.put(o.min_leaf_size), out.put(o.bin_count);
  out.put(o.traversal_cost), out.put(o.intersection_cost), out.put(o.spatial_alpha);
  out.put(o.spatial_bins), out.put(o.reference_budget);
  out.put_string(o.optimize_from);
  out.put(o.optimize_iterations), out.put(o.optimize_seconds);
  out.put_string(o.collapse_from);
  out.put_string(o.kernel);
  for (bool flag : {o.packets, o.gpu_speculative, o.gpu_sort_rays, o.gpu_persistent})
    out.put(std::uint8_t(flag));
}

BuildOptions get_options(ByteReader& in) {
  BuildOptions o;
  o.structure = in.get_string("structure");
  o.threads = in.get<std::uint32_t>("threads");
  o.max_leaf_size = in.get<std::uint32_t>("max_leaf_size");
  o.min_leaf_size = in.get<std::uint32_t>("min_leaf_size");
  o.bin_count = in.get<std::uint32_t>("bin_count");
  o.traversal_cost = in.get<float>("traversal_cost");
  o.intersection_cost = in.get<float>("intersection_cost");
  o.spatial_alpha = in.get<float>("spatial_alpha");
  o.spatial_bins = in.get<std::uint32_t>("spatial_bins");
  o.reference_budget = in.get<float>("reference_budget");
  o.optimize_from = in.get_string("optimize_from");
  o.optimize_iterations = in.get<std::uint32_t>("optimize_iterations");
  o.optimize_seconds = in.get<double>("optimize_seconds");
  o.collapse_from = in.get_string("collapse_from");
  o.kernel = in.get_string("kernel");
  for (bool* flag : {&o.packets, &o.gpu_speculative, &o.gpu_sort_rays, &o.gpu_persistent})
    *flag = in.get<std::uint8_t>("flags") != 0;
  return o;
}

std::uint64_t mesh_fingerprint(const Mesh& mesh) {
  const auto v = mesh.vertices();
  const auto f = mesh.faces();
  const std::uint64_t hv = hash_bytes(reinterpret_cast<const std::uint8_t*>(v.data()),
                                      v.size() * sizeof(Vec3f));
  return hash_bytes(reinterpret_cast<const std::uint8_t*>(f.data()), f.size() * sizeof(f[0]), hv);
}

}  // namespace

std::vector<std::uint8_t> Accel::to_bytes(const std::string& metadata) const {
  const Impl& impl = *impl_;
  ByteWriter payload;
  payload.put_string(HITSCAN_VERSION_STRING);
  payload.put_string(metadata);
  put_options(payload, impl.options);
  std::vector<Vec3f> vertices(impl.mesh.vertices().begin(), impl.mesh.vertices().end());
  std::vector<Mesh::Face> faces(impl.mesh.faces().begin(), impl.mesh.faces().end());
  payload.put_array(vertices);
  payload.put_array(faces);
  payload.put(mesh_fingerprint(impl.mesh));
  payload.put(impl.stats.build_seconds), payload.put(impl.stats.build_sah_cost);
  payload.put(std::uint64_t(impl.stats.refits)), payload.put(impl.build_box_per_surface);
  impl.structure->save(payload);
  const std::vector<std::uint8_t>& body = payload.bytes();
  ByteWriter out;
  for (char c : scene_magic) out.put(c);
  out.put(scene_format), out.put(std::uint32_t(0));
  out.put(std::uint64_t(body.size())), out.put(hash_bytes(body.data(), body.size()));
  std::vector<std::uint8_t> bytes = std::move(out.bytes());
  bytes.insert(bytes.end(), body.begin(), body.end());
  return bytes;
}

Accel Accel::from_bytes(const std::uint8_t* data, std::size_t size, const LoadOptions& options) {
  const char* where = "load()";
  const auto refuse = [&](const std::string& why) {
    throw Error(ErrorCode::io_error, std::string(where) + ": " + why);
  };
  if (size < header_bytes || std::memcmp(data, scene_magic, sizeof scene_magic) != 0)
    refuse("not a saved hitscan scene (no header; " + std::to_string(size) + " bytes)");
  ByteReader head(data + sizeof scene_magic, header_bytes - sizeof scene_magic, where);
  const auto format = head.get<std::uint32_t>("format version");
  head.get<std::uint32_t>("reserved");
  const auto payload_size = head.get<std::uint64_t>("payload size");
  const auto checksum = head.get<std::uint64_t>("checksum");
  if (format != scene_format)
    refuse("a scene of format version " + std::to_string(format) + "; this hitscan (" +
           HITSCAN_VERSION_STRING + ") reads version " + std::to_string(scene_format));
  if (payload_size != size - header_bytes)
    refuse("the file holds " + std::to_string(size - header_bytes) + " bytes of its " +
           std::to_string(payload_size) + "; it is truncated or was extended");
  const std::uint8_t* body = data + header_bytes;
  if (hash_bytes(body, payload_size) != checksum)
    refuse("checksum mismatch: the file is corrupted");
  ByteReader in(body, payload_size, where);
  const std::string version = in.get_string("library version");
  if (version != HITSCAN_VERSION_STRING)
    refuse("saved by hitscan " + version + "; this is hitscan " + HITSCAN_VERSION_STRING +
           ", whose trees may differ: build and save it again");
  auto impl = std::make_unique<Impl>();
  impl->metadata = in.get_string("metadata");
  impl->options = get_options(in);
  validate_build_options(impl->options, where);
  const std::vector<Vec3f> vertices = in.get_array<Vec3f>("vertices");
  const std::vector<Mesh::Face> faces = in.get_array<Mesh::Face>("faces");
  impl->mesh = Mesh::from_arrays(reinterpret_cast<const float*>(vertices.data()), vertices.size(),
                                 reinterpret_cast<const std::uint32_t*>(faces.data()),
                                 faces.size(), where);
  const std::uint64_t fingerprint = in.get<std::uint64_t>("mesh fingerprint");
  if (fingerprint != mesh_fingerprint(impl->mesh)) in.fail("mesh", "differs from its fingerprint");
  if (options.expected_mesh && mesh_fingerprint(*options.expected_mesh) != fingerprint)
    refuse("the scene was saved for another mesh (" + std::to_string(vertices.size()) +
           " vertices, " + std::to_string(faces.size()) + " faces; the mesh given has " +
           std::to_string(options.expected_mesh->vertices().size()) + " and " +
           std::to_string(options.expected_mesh->triangle_count()) + ")");
  const double build_seconds = in.get<double>("build seconds");
  const double build_sah_cost = in.get<double>("build SAH cost");
  const auto refits = in.get<std::uint64_t>("refits");
  impl->build_box_per_surface = in.get<double>("box per surface");
  const StructureEntry* entry = nullptr;
  for (const auto& e : registry())
    if (e.name == impl->options.structure) entry = &e;
  if (entry->load) {
    impl->structure = entry->load(in, impl->mesh, impl->options);
    impl->stats = figures_since_build(*impl->structure, impl->mesh, impl->options, build_seconds,
                                      build_sah_cost, refits, impl->build_box_per_surface);
  } else {
    BuildOptions rebuild = impl->options;
    rebuild.threads = options.threads;
    impl->structure = build_structure(impl->mesh, rebuild, impl->stats);
    impl->build_box_per_surface = box_per_surface(impl->mesh);
  }
  if (in.left() != 0) in.fail("end of the tree", "is followed by " + std::to_string(in.left()) +
                                                     " more bytes");
  return Accel(std::move(impl));
}

void Accel::save(const std::string& path, const std::string& metadata) const {
  const std::vector<std::uint8_t> bytes = to_bytes(metadata);
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    out.close();
    if (!out) {
      const std::string why = std::strerror(errno);
      std::remove(tmp.c_str());
      throw Error(ErrorCode::io_error, "save(): cannot write " + path + " (" + why + ")");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    throw Error(ErrorCode::io_error, "save(): cannot write " + path + " (" + why + ")");
  }
}

Accel Accel::load(const std::string& path, const LoadOptions& options) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in)
    throw Error(ErrorCode::io_error,
                "load(): cannot open " + path + " (" + std::strerror(errno) + ")");
  const std::streamsize size = in.tellg();
  std::vector<std::uint8_t> bytes(std::size_t(std::max<std::streamsize>(size, 0)));
  in.seekg(0);
  if (size < 0 || !in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw Error(ErrorCode::io_error, "load(): cannot read " + path);
  try {
    return from_bytes(bytes.data(), bytes.size(), options);
  } catch (const Error& e) {
    throw Error(e.code(), std::string(e.what()) + " (" + path + ")");
  }
}

const std::string& Accel::metadata() const { return impl_->metadata; }
const BuildOptions& Accel::build_options() const { return impl_->options; }

namespace {

// exclude_prim names a triangle of the mesh or none: any other id is a caller's bug.
void check_excluded(const RayBatchView& rays, std::size_t triangles, const char* where) {
  if (!rays.exclude_prim) return;
  for (std::size_t i = 0; i < rays.count; ++i) {
    const std::int32_t id = rays.exclude_prim[i];
    if (id != invalid_prim && (id < 0 || std::size_t(id) >= triangles))
      throw Error(ErrorCode::index_out_of_range,
                  std::string(where) + ": exclude_prim[" + std::to_string(i) + "] = " +
                      std::to_string(id) + "; expected -1 (none) or a triangle id in [0, " +
                      std::to_string(triangles) + ")");
  }
}

// The one batch loop behind the four queries: validate every ray, then chunks over the pool,
// of the size the structure asks for. With an Interrupt, every chunk checks it first (a
// thread's range is cut into chunks even on one thread), and the call throws once stopped.
template <typename Trace>
void run_batch(const Structure& structure, const RayBatchView& rays, const char* where,
               const QueryOptions& options, Trace trace, std::size_t triangles) {
  validate_batch(rays, where, options.threads);
  check_excluded(rays, triangles, where);
  parallel_chunks(rays.count, structure.ray_grain(rays.count), options, where, trace);
}

}  // namespace

void Accel::intersect(const RayBatchView& rays, const HitBatchView& hits,
                      const QueryOptions& options) const {
  run_batch(*impl_->structure, rays, "intersect()", options,
            [&](std::size_t begin, std::size_t end) {
    impl_->structure->intersect(rays, begin, end, hits, nullptr);
  }, impl_->mesh.triangle_count());
}

void Accel::intersect_counted(const RayBatchView& rays, const HitBatchView& hits,
                              const CounterBatchView& counters, const QueryOptions& options) const {
  run_batch(*impl_->structure, rays, "intersect()", options,
            [&](std::size_t begin, std::size_t end) {
    impl_->structure->intersect(rays, begin, end, hits, &counters);
  }, impl_->mesh.triangle_count());
}

void Accel::occluded(const RayBatchView& rays, std::uint8_t* out, const QueryOptions& options) const {
  run_batch(*impl_->structure, rays, "occluded()", options,
            [&](std::size_t begin, std::size_t end) {
    impl_->structure->occluded(rays, begin, end, out, nullptr);
  }, impl_->mesh.triangle_count());
}

void Accel::occluded_counted(const RayBatchView& rays, std::uint8_t* out,
                             const CounterBatchView& counters, const QueryOptions& options) const {
  run_batch(*impl_->structure, rays, "occluded()", options,
            [&](std::size_t begin, std::size_t end) {
    impl_->structure->occluded(rays, begin, end, out, &counters);
  }, impl_->mesh.triangle_count());
}

namespace {

void require_all_hits(const Structure& structure, const std::string& name, const char* where) {
  if (!structure.supports_all_hits())
    throw Error(ErrorCode::unsupported,
                std::string(where) + ": " + name +
                    " has no all-hits traversal; build naive or a tree (bvh2.*, bvh4, bvh8, "
                    "kdtree.sah, octree)");
}

// The hits of one chunk of rays, collected by one worker.
struct ChunkHits {
  std::size_t begin;
  std::vector<HitRecord> records;
};

}  // namespace

HitList Accel::intersect_all(const RayBatchView& rays, const AllHitsOptions& all,
                             const QueryOptions& options) const {
  const char* where = "intersect_all()";
  require_all_hits(*impl_->structure, impl_->stats.structure, where);
  // One traversal per ray: each chunk keeps its hits, and the counts per ray then give every
  // chunk its place in the result.
  std::vector<std::uint32_t> counts(rays.count);
  std::vector<ChunkHits> chunks;
  std::mutex mutex;
  run_batch(*impl_->structure, rays, where, options, [&](std::size_t begin, std::size_t end) {
    RayHitCollector sink(impl_->mesh, all, counts.data(), true);
    impl_->structure->intersect_all(rays, begin, end, sink);
    const std::lock_guard<std::mutex> lock(mutex);
    chunks.push_back({begin, std::move(sink.records())});
  }, impl_->mesh.triangle_count());
  HitList list;
  list.offsets.resize(rays.count + 1);
  for (std::size_t i = 0; i < rays.count; ++i) list.offsets[i + 1] = list.offsets[i] + counts[i];
  const std::size_t total = list.offsets.back();
  list.t.resize(total), list.u.resize(total), list.v.resize(total), list.prim.resize(total);
  ThreadPool::global().parallel_for(chunks.size(), 1, options.threads,
                                    [&](std::size_t first, std::size_t last) {
    for (std::size_t c = first; c < last; ++c) {
      const std::size_t at = list.offsets[chunks[c].begin];
      const std::vector<HitRecord>& records = chunks[c].records;
      for (std::size_t k = 0; k < records.size(); ++k) {
        list.t[at + k] = records[k].t;
        list.u[at + k] = records[k].u;
        list.v[at + k] = records[k].v;
        list.prim[at + k] = static_cast<std::int32_t>(records[k].prim);
      }
    }
  });
  return list;
}

void Accel::count_hits(const RayBatchView& rays, std::uint32_t* out, Dedup dedup,
                       const QueryOptions& options) const {
  const char* where = "count_hits()";
  require_all_hits(*impl_->structure, impl_->stats.structure, where);
  run_batch(*impl_->structure, rays, where, options, [&](std::size_t begin, std::size_t end) {
    RayHitCollector sink(impl_->mesh, {0, dedup}, out, false);
    impl_->structure->intersect_all(rays, begin, end, sink);
  }, impl_->mesh.triangle_count());
}

void Accel::visible(const float* p, const float* q, std::size_t count, float eps, std::uint8_t* out,
                    const QueryOptions& options) const {
  const SegmentRays segments(p, q, count, eps, impl_->mesh.bounds_min(), impl_->mesh.bounds_max(),
                             "visible()");
  occluded(segments.rays(p), out, options);
  for (std::size_t i = 0; i < count; ++i) out[i] = out[i] ? 0 : 1;
}

namespace {

// Every point finite before anything is written.
void validate_points(const float* points, std::size_t count, const char* where) {
  for (std::size_t i = 0; i < 3 * count; ++i)
    if (!std::isfinite(points[i]))
      throw Error(ErrorCode::non_finite, std::string(where) + ": points[" +
                                             std::to_string(i / 3) + "] = " +
                                             format_point(points + 3 * (i / 3)) +
                                             "; expected finite coordinates");
}

Vec3d point_at(const float* points, std::size_t i) {
  return {points[3 * i], points[3 * i + 1], points[3 * i + 2]};
}

}  // namespace

void Accel::closest_points(const float* points, std::size_t count, float max_distance,
                           const ClosestPointBatchView& out, const QueryOptions& options) const {
  const char* where = "closest_points()";
  if (!(max_distance >= 0.0f))
    throw Error(ErrorCode::invalid_option, std::string(where) + ": max_distance = " +
                                               format_number(max_distance) +
                                               "; expected a number >= 0 (or +inf)");
  validate_points(points, count, where);
  const PointQueries& pq = impl_->point_queries();
  const double reach2 = double(max_distance) * double(max_distance);
  parallel_chunks(count, 256, options, where, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const ClosestPoint c = pq.closest(point_at(points, i), reach2);
      const float nan = std::numeric_limits<float>::quiet_NaN();
      for (int k = 0; k < 3; ++k)
        if (out.point) out.point[3 * i + k] = c.found() ? float((&c.on.point.x)[k]) : nan;
      if (out.prim) out.prim[i] = c.found() ? std::int32_t(c.prim) : invalid_prim;
      if (out.u) out.u[i] = c.found() ? float(c.on.u) : 0.0f;
      if (out.v) out.v[i] = c.found() ? float(c.on.v) : 0.0f;
      if (out.distance)
        out.distance[i] = c.found() ? float(std::sqrt(c.on.distance2))
                                    : std::numeric_limits<float>::infinity();
    }
  });
}

void Accel::signed_distance(const float* points, std::size_t count, float* out,
                            const QueryOptions& options) const {
  const char* where = "signed_distance()";
  validate_points(points, count, where);
  const PointQueries& pq = impl_->point_queries();
  const bool closed = pq.topology().closed();
  parallel_chunks(count, 256, options, where, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const Vec3d p = point_at(points, i);
      const ClosestPoint c = pq.closest(p, std::numeric_limits<double>::infinity());
      const float distance = float(std::sqrt(c.on.distance2));
      if (closed) out[i] = distance * float(pq.side(p, c));
      else out[i] = std::abs(pq.winding_number(p, 2.0)) >= 0.5 ? -distance : distance;
    }
  });
}

void Accel::winding_number(const float* points, std::size_t count, float* out, float beta,
                           const QueryOptions& options) const {
  const char* where = "winding_number()";
  if (!(beta > 0.0f))
    throw Error(ErrorCode::invalid_option, std::string(where) + ": beta = " + format_number(beta) +
                                               "; expected a number > 0 (or +inf)");
  validate_points(points, count, where);
  const PointQueries& pq = impl_->point_queries();
  parallel_chunks(count, 256, options, where, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) out[i] = float(pq.winding_number(point_at(points, i), beta));
  });
}

MeshTopology Accel::topology() const { return impl_->point_queries().topology(); }

std::vector<std::string> kernels() {
  std::vector<std::string> names;
  for (Isa isa : supported_isas()) names.push_back(isa_name(isa));
  return names;
}

AccelStats Accel::stats(Interrupt* interrupt) const {
  std::lock_guard lock(impl_->quality_mutex);
  if (!impl_->quality_done) {
    // An exception leaves quality_done false: the next call computes the figures again.
    impl_->structure->fill_quality(impl_->stats, ThreadPool::global(), interrupt);
    impl_->quality_done = true;
  }
  return impl_->stats;
}
const Mesh& Accel::mesh() const { return impl_->mesh; }

std::vector<NodeBox> Accel::node_boxes() const {
  return impl_->structure->node_boxes(impl_->stats.structure);
}

}  // namespace hitscan
