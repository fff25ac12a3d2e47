// hitscan_embree3_peer: Embree 3 (Debian's libembree-dev, 3.13) timed on hitscan's benchmark
// rays, so that `hitscan bench --compare embree` can put a native, multithreaded Embree next
// to hitscan (embreex, the Python peer, is a serial loop: 1 thread only).
//
// Reads a mesh and ray sets from the small binary files python/hitscan/bench.py writes, builds
// an Embree 3 scene (build quality as asked; robust flag off), and times, at each thread count
// T, the median of R runs after a warm-up of
//   single:   rtcIntersect1 / rtcOccluded1, one ray at a time;
//   packet16: rtcIntersect16 / rtcOccluded16 on 16 consecutive rays (a valid mask for the tail).
// Work is split like hitscan's: chunks of 256 rays taken from an atomic counter by T threads
// (the calling thread and T - 1 std::threads). Each timed run fills Embree's ray structures
// from the input arrays and writes prim/t/u/v (or occluded) per ray, as hitscan's queries do.
// The build is timed too (median of R after a warm-up, on a device created with threads=T).
//
// Prints one JSON object on stdout; with --hits DIR also writes each kind's answers of the
// last timed run to DIR/KIND.MODE.hits, which bench.py compares with naive. The file formats,
// the split over threads and the timing are bench/peer_driver.hpp's, shared with the tinybvh
// driver. A hit counts when tmin < t < tmax: Embree's tnear = tmin and tfar = tmax.

#include <embree3/rtcore.h>

#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "peer_driver.hpp"

namespace {

using peer::Answers;
using peer::fail;
using peer::json_string;
using peer::kChunk;
using peer::kInf;
using peer::MeshData;
using peer::RaySet;
using peer::split;
using peer::to_int;

void trace_single(RTCScene scene, const RaySet& s, Answers& a, std::size_t b, std::size_t e) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  for (std::size_t i = b; i < e; ++i) {
    RTCRay ray;
    ray.org_x = s.org[3 * i];
    ray.org_y = s.org[3 * i + 1];
    ray.org_z = s.org[3 * i + 2];
    ray.tnear = s.tmin[i];
    ray.dir_x = s.dir[3 * i];
    ray.dir_y = s.dir[3 * i + 1];
    ray.dir_z = s.dir[3 * i + 2];
    ray.time = 0.f;
    ray.tfar = s.tmax[i];
    ray.mask = ~0u;
    ray.id = 0;
    ray.flags = 0;
    if (s.occluded) {
      rtcOccluded1(scene, &ctx, &ray);
      a.occluded[i] = ray.tfar < 0.f;  // Embree sets tfar to -inf on a hit
      continue;
    }
    RTCRayHit rh;
    rh.ray = ray;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &ctx, &rh);
    const bool hit = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
    a.prim[i] = hit ? static_cast<std::int32_t>(rh.hit.primID) : -1;
    a.t[i] = hit ? rh.ray.tfar : kInf;
    a.u[i] = hit ? rh.hit.u : 0.f;
    a.v[i] = hit ? rh.hit.v : 0.f;
  }
}

// Fills lanes [0, m) of a 16-wide packet (the rest stay invalid) from rays b, b + 1, ...
template <class Ray16>
void fill16(Ray16& r, int* valid, const RaySet& s, std::size_t b, std::size_t m) {
  for (std::size_t j = 0; j < 16; ++j) {
    const std::size_t i = b + std::min(j, m - 1);  // the tail lanes repeat the last ray
    valid[j] = j < m ? -1 : 0;
    r.org_x[j] = s.org[3 * i];
    r.org_y[j] = s.org[3 * i + 1];
    r.org_z[j] = s.org[3 * i + 2];
    r.tnear[j] = s.tmin[i];
    r.dir_x[j] = s.dir[3 * i];
    r.dir_y[j] = s.dir[3 * i + 1];
    r.dir_z[j] = s.dir[3 * i + 2];
    r.time[j] = 0.f;
    r.tfar[j] = s.tmax[i];
    r.mask[j] = ~0u;
    r.id[j] = 0;
    r.flags[j] = 0;
  }
}

void trace_packet16(RTCScene scene, const RaySet& s, Answers& a, std::size_t b, std::size_t e) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(64) int valid[16];
  for (std::size_t p = b; p < e; p += 16) {
    const std::size_t m = std::min<std::size_t>(16, e - p);
    if (s.occluded) {
      alignas(64) RTCRay16 ray;
      fill16(ray, valid, s, p, m);
      rtcOccluded16(valid, scene, &ctx, &ray);
      for (std::size_t j = 0; j < m; ++j) a.occluded[p + j] = ray.tfar[j] < 0.f;
      continue;
    }
    alignas(64) RTCRayHit16 rh;
    fill16(rh.ray, valid, s, p, m);
    for (std::size_t j = 0; j < 16; ++j) {
      rh.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, scene, &ctx, &rh);
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = p + j;
      const bool hit = rh.hit.geomID[j] != RTC_INVALID_GEOMETRY_ID;
      a.prim[i] = hit ? static_cast<std::int32_t>(rh.hit.primID[j]) : -1;
      a.t[i] = hit ? rh.ray.tfar[j] : kInf;
      a.u[i] = hit ? rh.hit.u[j] : 0.f;
      a.v[i] = hit ? rh.hit.v[j] : 0.f;
    }
  }
}

void on_error(void*, RTCError code, const char* msg) {
  fail("Embree error " + std::to_string(static_cast<int>(code)) + ": " + (msg ? msg : ""));
}

RTCScene build_scene(RTCDevice device, const MeshData& m, RTCBuildQuality quality) {
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_NONE);  // robust off: Embree's default, fastest
  rtcSetSceneBuildQuality(scene, quality);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetGeometryBuildQuality(geom, quality);
  // Embree's own buffers (padded as it needs); the copy is part of the timed build.
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), m.vertex_count));
  auto* f = static_cast<std::int32_t*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(std::int32_t), m.face_count));
  std::memcpy(v, m.vertices.data(), m.vertices.size() * sizeof(float));
  std::memcpy(f, m.faces.data(), m.faces.size() * sizeof(std::int32_t));
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);  // the BVH is built here
  return scene;
}

const char* tasking_name(ssize_t t) {
  switch (t) {
    case 0:
      return "internal";
    case 1:
      return "TBB";
    case 2:
      return "PPL";
    default:
      return "unknown";
  }
}

void usage() {
  std::printf(
      "usage: hitscan_embree3_peer --mesh FILE --rays NAME=FILE [--rays NAME=FILE ...]\n"
      "                            [--threads 1,2] [--repeat 5] [--modes single,packet16]\n"
      "                            [--quality low|medium|high] [--hits DIR]\n"
      "       hitscan_embree3_peer --version\n"
      "Times Embree 3 on the given rays; prints JSON on stdout (see the comment at the top of\n"
      "bench/embree3_peer.cpp for the file formats). --threads: thread counts (>= 1);\n"
      "--repeat: timed runs and builds after a warm-up (median); --quality: Embree's build\n"
      "quality (default medium, Embree's default; high adds spatial splits); --hits DIR: write\n"
      "each ray set's answers to DIR/NAME.MODE.hits.\n");
}

}  // namespace

int main(int argc, char** argv) {
  peer::program = "hitscan_embree3_peer";
  std::string quality_name = "medium";
  std::vector<std::string> modes{"single", "packet16"};
  const peer::PeerArgs args = peer::parse_peer_args(argc, argv, usage, [&](peer::Flags& f) {
    if (f.is("--modes")) modes = peer::names_from(f.value(), "--modes", {"single", "packet16"});
    else if (f.is("--quality")) quality_name = f.value();
    else return false;
    return true;
  });
  const std::map<std::string, RTCBuildQuality> qualities{{"low", RTC_BUILD_QUALITY_LOW},
                                                         {"medium", RTC_BUILD_QUALITY_MEDIUM},
                                                         {"high", RTC_BUILD_QUALITY_HIGH}};
  if (!qualities.count(quality_name))
    fail("--quality " + quality_name + "; expected low, medium or high");
  const RTCBuildQuality quality = qualities.at(quality_name);

  RTCDevice probe = rtcNewDevice("threads=1");
  if (!probe)
    fail("rtcNewDevice failed (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  const std::string about =
      "\"embree_version\": " + json_string(RTC_VERSION_STRING) + ", \"native_ray16\": " +
      (rtcGetDeviceProperty(probe, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) ? "true" : "false") +
      ", \"tasking_system\": " +
      json_string(tasking_name(rtcGetDeviceProperty(probe, RTC_DEVICE_PROPERTY_TASKING_SYSTEM)));
  rtcReleaseDevice(probe);
  if (args.version) {
    std::printf("{\"peer\": \"embree3\", %s}\n", about.c_str());
    return 0;
  }

  const MeshData mesh = peer::read_mesh(args.mesh_path);
  std::vector<RaySet> sets;
  for (const auto& [name, path] : args.ray_paths) sets.push_back(peer::read_rays(name, path));
  std::vector<Answers> answers;
  for (const auto& s : sets) answers.emplace_back(s);

  // results[set][mode][threads] = median seconds
  std::map<std::string, std::map<std::string, std::map<int, double>>> results;
  std::map<int, double> build_seconds;
  for (int threads : args.thread_counts) {
    const std::string config = "threads=" + std::to_string(threads);
    RTCDevice device = rtcNewDevice(config.c_str());
    if (!device) fail("rtcNewDevice(" + config + ") failed");
    rtcSetDeviceErrorFunction(device, on_error, nullptr);
    rtcReleaseScene(build_scene(device, mesh, quality));  // warm-up: TBB threads, allocator
    std::vector<double> builds;
    RTCScene scene = nullptr;
    for (int r = 0; r < args.repeat; ++r) {
      if (scene) rtcReleaseScene(scene);
      builds.push_back(peer::seconds([&] { scene = build_scene(device, mesh, quality); }));
    }
    build_seconds[threads] = peer::median(builds);
    for (std::size_t k = 0; k < sets.size(); ++k) {
      const RaySet& s = sets[k];
      for (const auto& mode : modes) {
        auto run = [&] {
          peer::parallel_chunks(s.n, threads, [&](std::size_t b, std::size_t e) {
            if (mode == "single")
              trace_single(scene, s, answers[k], b, e);
            else
              trace_packet16(scene, s, answers[k], b, e);
          });
        };
        results[s.name][mode][threads] = peer::median_seconds(args.repeat, run);
        if (!args.hits_dir.empty() && threads == args.thread_counts.back())
          peer::write_answers(args.hits_dir + "/" + s.name + "." + mode + ".hits", s,
                              answers[k]);
      }
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }

  std::string out =
      "{\"peer\": \"embree3\", " + about + ", \"build_quality\": " + json_string(quality_name) +
      ", \"scene_flags\": \"none (robust off)\", \"chunk_rays\": " + std::to_string(kChunk) +
      ", \"repeat\": " + std::to_string(args.repeat) +
      ", \"triangles\": " + std::to_string(mesh.face_count) +
      ", \"threads\": " + peer::json_int_list(args.thread_counts) +
      ", \"build_seconds\": " + peer::json_per_thread(build_seconds) + ", \"rays\": {";
  for (std::size_t k = 0; k < sets.size(); ++k) {
    const RaySet& s = sets[k];
    out += (k ? ", " : "") + json_string(s.name) + ": {\"rays\": " + std::to_string(s.n) +
           ", \"query\": " + json_string(s.occluded ? "occluded" : "intersect") +
           ", \"seconds\": {";
    for (std::size_t m = 0; m < modes.size(); ++m)
      out += (m ? ", " : "") + json_string(modes[m]) + ": " +
             peer::json_per_thread(results[s.name][modes[m]]);
    out += "}}";
  }
  out += "}}";
  std::printf("%s\n", out.c_str());
  return 0;
}
