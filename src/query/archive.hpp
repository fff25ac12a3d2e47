// The bytes of a saved Accel (Accel::save / Accel::load): little-endian fields appended in
// order, arrays of trivially copyable records as a count and their bytes. The reader checks
// every read against the end, so a truncated or corrupted file is refused with an Error
// naming the field, never read past.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "hitscan/error.hpp"

namespace hitscan {

static_assert(std::endian::native == std::endian::little,
              "saved scenes are little-endian; this build would need byte swaps");

class ByteWriter {
 public:
  template <typename T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
    bytes_.insert(bytes_.end(), p, p + sizeof(T));
  }
  void put_string(const std::string& s) {
    put(std::uint64_t(s.size()));
    bytes_.insert(bytes_.end(), s.begin(), s.end());
  }
  template <typename T>
  void put_array(const std::vector<T>& values) {
    static_assert(std::is_trivially_copyable_v<T>);
    put(std::uint64_t(values.size()));
    const auto* p = reinterpret_cast<const std::uint8_t*>(values.data());
    bytes_.insert(bytes_.end(), p, p + values.size() * sizeof(T));
  }
  std::vector<std::uint8_t>& bytes() { return bytes_; }

 private:
  std::vector<std::uint8_t> bytes_;
};

class ByteReader {
 public:
  /// `where` names the caller in errors ("load()").
  ByteReader(const std::uint8_t* data, std::size_t size, const char* where)
      : data_(data), size_(size), where_(where) {}

  template <typename T>
  T get(const char* field) {
    static_assert(std::is_trivially_copyable_v<T>);
    T value;
    std::memcpy(&value, take(sizeof(T), field), sizeof(T));
    return value;
  }
  std::string get_string(const char* field) {
    const std::uint64_t n = get<std::uint64_t>(field);
    const auto* p = reinterpret_cast<const char*>(take(n, field));
    return std::string(p, p + n);
  }
  template <typename T>
  std::vector<T> get_array(const char* field) {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::uint64_t n = get<std::uint64_t>(field);
    if (n > (size_ - pos_) / sizeof(T)) fail(field, "runs past the end");
    std::vector<T> out(n);
    std::memcpy(out.data(), take(n * sizeof(T), field), n * sizeof(T));
    return out;
  }
  std::size_t left() const { return size_ - pos_; }
  [[noreturn]] void fail(const char* field, const std::string& why) const {
    throw Error(ErrorCode::io_error, std::string(where_) + ": " + field + " at byte " +
                                         std::to_string(pos_) + " " + why +
                                         "; the file is truncated or corrupted");
  }

 private:
  const std::uint8_t* take(std::uint64_t n, const char* field) {
    if (n > size_ - pos_) fail(field, "runs past the end");
    const std::uint8_t* p = data_ + pos_;
    pos_ += n;
    return p;
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  const char* where_;
};

/// 64-bit hash of bytes, 8 at a time (a multiply-xorshift mix; not cryptographic): the file's
/// checksum and the mesh's fingerprint.
inline std::uint64_t hash_bytes(const std::uint8_t* data, std::size_t size,
                                std::uint64_t seed = 0x9E3779B97F4A7C15ull) {
  std::uint64_t h = seed ^ (size * 0xC2B2AE3D27D4EB4Full);
  const auto mix = [](std::uint64_t x) {
    x ^= x >> 33, x *= 0xFF51AFD7ED558CCDull, x ^= x >> 33;
    return x;
  };
  std::size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ mix(w)) * 0x9E3779B97F4A7C15ull;
  }
  std::uint64_t tail = 0;
  std::memcpy(&tail, data + i, size - i);
  h = (h ^ mix(tail ^ (size - i))) * 0x9E3779B97F4A7C15ull;
  return mix(h);
}

}  // namespace hitscan
