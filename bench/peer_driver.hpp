// What every peer driver in bench/ shares (hitscan_embree3_peer, hitscan_tinybvh_peer): the
// input files python/hitscan/bench writes, the answer files it reads back, the JSON helpers
// and the chunked timing loop: chunks of kChunk rays from an atomic counter over T threads, as
// hitscan's parallel_for (the arguments and medians: driver_args.hpp). Header-only; the standard
// library only, so that each driver links its peer and nothing of hitscan.
//
// Input formats (little endian, no padding):
//   mesh: "HSMESH01", uint64 vertex count V, uint64 face count F, float32 [V][3], int32 [F][3]
//   rays: "HSRAYS01", uint64 N, uint32 query (0 intersect, 1 occluded), uint32 0,
//         float32 origins [N][3], directions [N][3], tmin [N], tmax [N]
// A hit counts when tmin < t < tmax, t parametric (in units of the direction's length).
// Answer files (--hits DIR, DIR/NAME.MODE.hits): intersect: int32 prim[n], float32 t[n], u[n],
// v[n], a miss is prim -1, t inf; occluded: uint8 [n], 1 = blocked.

#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "driver_args.hpp"

namespace peer {

constexpr std::size_t kChunk = 256;  // rays per work item, as hitscan's parallel_for
constexpr float kInf = std::numeric_limits<float>::infinity();

using namespace driver;  // fail, program, timing and argument helpers

inline std::vector<char> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) fail("cannot open " + path);
  const auto size = static_cast<std::size_t>(f.tellg());
  std::vector<char> data(size);
  f.seekg(0);
  f.read(data.data(), static_cast<std::streamsize>(size));
  if (!f) fail("cannot read " + path);
  return data;
}

// Reads the header fields and arrays in order, checking the file is exactly as long as they say.
class Reader {
 public:
  Reader(std::vector<char> data, std::string path)
      : data_(std::move(data)), path_(std::move(path)) {}
  void magic(const char (&m)[9]) {
    if (data_.size() < 8 || std::memcmp(data_.data(), m, 8) != 0)
      fail(path_ + ": not a " + std::string(m, 8) + " file");
    pos_ = 8;
  }
  template <class T>
  T scalar() {
    T x;
    take(&x, sizeof(T));
    return x;
  }
  template <class T>
  std::vector<T> array(std::uint64_t n) {
    if (n > (data_.size() - pos_) / sizeof(T)) fail(path_ + ": shorter than its header says");
    std::vector<T> v(n);
    take(v.data(), n * sizeof(T));
    return v;
  }
  void done() const {
    if (pos_ != data_.size()) fail(path_ + ": longer than its header says");
  }

 private:
  void take(void* out, std::size_t bytes) {
    if (bytes > data_.size() - pos_) fail(path_ + ": shorter than its header says");
    std::memcpy(out, data_.data() + pos_, bytes);
    pos_ += bytes;
  }
  std::vector<char> data_;
  std::string path_;
  std::size_t pos_ = 0;
};

struct MeshData {
  std::vector<float> vertices;      // [V][3]
  std::vector<std::int32_t> faces;  // [F][3]
  std::size_t vertex_count = 0, face_count = 0;
};

inline MeshData read_mesh(const std::string& path) {
  Reader r(read_file(path), path);
  r.magic("HSMESH01");
  MeshData m;
  m.vertex_count = r.scalar<std::uint64_t>();
  m.face_count = r.scalar<std::uint64_t>();
  m.vertices = r.array<float>(3 * m.vertex_count);
  m.faces = r.array<std::int32_t>(3 * m.face_count);
  r.done();
  for (std::size_t i = 0; i < m.faces.size(); ++i)
    if (m.faces[i] < 0 || static_cast<std::size_t>(m.faces[i]) >= m.vertex_count)
      fail(path + ": faces[" + std::to_string(i / 3) + ", " + std::to_string(i % 3) +
           "] = " + std::to_string(m.faces[i]) + "; expected 0 <= index < " +
           std::to_string(m.vertex_count));
  return m;
}

struct RaySet {
  std::string name;
  bool occluded = false;
  std::size_t n = 0;
  std::vector<float> org, dir, tmin, tmax;
};

inline RaySet read_rays(const std::string& name, const std::string& path) {
  Reader r(read_file(path), path);
  r.magic("HSRAYS01");
  RaySet s;
  s.name = name;
  s.n = r.scalar<std::uint64_t>();
  const auto query = r.scalar<std::uint32_t>();
  if (query > 1) fail(path + ": query " + std::to_string(query) + "; expected 0 or 1");
  s.occluded = query == 1;
  r.scalar<std::uint32_t>();
  s.org = r.array<float>(3 * s.n);
  s.dir = r.array<float>(3 * s.n);
  s.tmin = r.array<float>(s.n);
  s.tmax = r.array<float>(s.n);
  r.done();
  return s;
}

// One ray set's answers, written by every timed run.
struct Answers {
  std::vector<std::int32_t> prim;
  std::vector<float> t, u, v;
  std::vector<std::uint8_t> occluded;
  explicit Answers(const RaySet& s) {
    if (s.occluded) {
      occluded.assign(s.n, 0);
    } else {
      prim.assign(s.n, -1);
      t.assign(s.n, 0.f);
      u.assign(s.n, 0.f);
      v.assign(s.n, 0.f);
    }
  }
};

inline void write_file(const std::string& path,
                       const std::vector<std::pair<const void*, std::size_t>>& parts) {
  std::ofstream f(path, std::ios::binary);
  for (const auto& [p, bytes] : parts)
    f.write(static_cast<const char*>(p), static_cast<std::streamsize>(bytes));
  if (!f) fail("cannot write " + path);
}

inline void write_answers(const std::string& path, const RaySet& s, const Answers& a) {
  if (s.occluded) {
    write_file(path, {{a.occluded.data(), s.n}});
  } else {
    write_file(path, {{a.prim.data(), 4 * s.n},
                      {a.t.data(), 4 * s.n},
                      {a.u.data(), 4 * s.n},
                      {a.v.data(), 4 * s.n}});
  }
}

// Chunks of kChunk rays from an atomic counter, on the calling thread and threads - 1 others
// (spawned per run: tens of microseconds, against milliseconds of tracing).
template <class F>
void parallel_chunks(std::size_t n, int threads, F&& f) {
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (;;) {
      const std::size_t b = next.fetch_add(kChunk, std::memory_order_relaxed);
      if (b >= n) return;
      f(b, std::min(n, b + kChunk));
    }
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
}

inline std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", x);
  return buf;
}

inline std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out + "\"";
}

// {"1": 0.5, "2": 0.25}: one figure per thread count.
inline std::string json_per_thread(const std::map<int, double>& per_thread) {
  std::string out = "{";
  bool first = true;
  for (const auto& [t, x] : per_thread) {
    out += (first ? "" : ", ") + json_string(std::to_string(t)) + ": " + json_number(x);
    first = false;
  }
  return out + "}";
}

inline std::string json_int_list(const std::vector<int>& xs) {
  std::string out = "[";
  for (std::size_t i = 0; i < xs.size(); ++i) out += (i ? ", " : "") + std::to_string(xs[i]);
  return out + "]";
}

// The flags every peer driver takes: --mesh FILE, --rays NAME=FILE (repeatable), --threads
// 1,2, --repeat N, --hits DIR, --version, --help.
struct PeerArgs {
  std::string mesh_path, hits_dir;
  std::vector<std::pair<std::string, std::string>> ray_paths;
  std::vector<int> thread_counts{1};
  int repeat = 5;
  bool version = false;
};

// Reads the command line; a driver's own flags go to own(f), which returns false for a flag it
// does not know either. --help prints usage() and exits; --mesh and --rays are required
// unless --version is given.
template <class Own>
PeerArgs parse_peer_args(int argc, char** argv, void (*usage)(), Own&& own) {
  PeerArgs a;
  for (Flags f(argc, argv); f.next();) {
    if (f.is("--mesh")) a.mesh_path = f.value();
    else if (f.is("--rays")) a.ray_paths.push_back(f.name_and_path());
    else if (f.is("--threads")) {
      a.thread_counts.clear();
      for (long t : f.integers(1)) a.thread_counts.push_back(int(t));
    } else if (f.is("--repeat")) a.repeat = int(f.integer(1));
    else if (f.is("--hits")) a.hits_dir = f.value();
    else if (f.is("--version")) a.version = true;
    else if (f.is("--help") || f.is("-h")) usage(), std::exit(0);
    else if (!own(f)) fail("unknown argument " + f.arg() + " (see --help)");
  }
  if (!a.version && (a.mesh_path.empty() || a.ray_paths.empty()))
    fail("--mesh and --rays are required (see --help)");
  return a;
}

}  // namespace peer
