// Accel::to_bytes / from_bytes / save / load: every structure answers bitwise as before it was
// saved; every kind of bad file is refused with a reason, never read past or half-loaded.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/error.hpp"
#include "hitscan/version.hpp"
#include "layouts/bvhn.hpp"
#include "query/archive.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

class SaveLoad : public ::testing::TestWithParam<std::string> {};

TEST_P(SaveLoad, TheLoadedSceneAnswersAsTheSavedOne) {
  const Scene scene = with_degenerates(600, 4);
  Accel accel = Accel::build(scene.mesh(), variant_options(GetParam()));
  const Rays rays = random_rays(scene, 1000, 6);
  const std::vector<std::uint8_t> bytes = accel.to_bytes("metadata: 1");
  const Accel loaded = Accel::from_bytes(bytes.data(), bytes.size());
  EXPECT_EQ(loaded.metadata(), "metadata: 1");
  EXPECT_EQ(accel.metadata(), "");
  EXPECT_TRUE(identical(intersect(accel, rays.view()), intersect(loaded, rays.view())));
  EXPECT_EQ(occluded(accel, rays.view()), occluded(loaded, rays.view()));
  const AccelStats a = accel.stats(), b = loaded.stats();
  EXPECT_EQ(a.structure, b.structure);
  EXPECT_EQ(a.nodes, b.nodes);
  EXPECT_TRUE(a.sah_cost == b.sah_cost || (std::isnan(a.sah_cost) && std::isnan(b.sah_cost)));
  EXPECT_EQ(a.memory_bytes, b.memory_bytes);
  // Saved again, the same bytes: a stored tree is read back, not rebuilt. (naive, dacrt and
  // cuda.bvh2 are rebuilt on load: their build time is the new build's.)
  const bool stored = GetParam() != "naive" && GetParam().rfind("dacrt", 0) != 0 &&
                      GetParam().rfind("cuda", 0) != 0;
  if (stored) {
    EXPECT_EQ(loaded.to_bytes("metadata: 1"), bytes);
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, SaveLoad, testing::ValuesIn(structure_variants()),
                         structure_test_name);

TEST(SaveLoad, RefitsAndTheirGrowthAreKept) {
  const Scene soup = random_soup(500, 3);
  Scene moved = soup;
  for (std::size_t i = 0; i < moved.vertices.size(); i += 3) moved.vertices[i] *= 1.5f;
  Accel accel = Accel::build(soup.mesh(), {"bvh8"});
  accel.update(moved.mesh(), {Rebuild::never});
  const std::vector<std::uint8_t> bytes = accel.to_bytes();
  const Accel loaded = Accel::from_bytes(bytes.data(), bytes.size());
  EXPECT_EQ(loaded.stats().refits, 1u);
  EXPECT_EQ(loaded.stats().sah_growth, accel.stats().sah_growth);
  EXPECT_EQ(loaded.stats().build_sah_cost, accel.stats().build_sah_cost);
  const Rays rays = random_rays(moved, 500, 1);
  EXPECT_TRUE(identical(intersect(accel, rays.view()), intersect(loaded, rays.view())));
}

/// The error from_bytes throws for bytes, with its code checked.
std::string refusal(const std::vector<std::uint8_t>& bytes, const LoadOptions& options = {}) {
  try {
    Accel::from_bytes(bytes.data(), bytes.size(), options);
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::io_error) << e.what();
    return e.what();
  }
  return "loaded";
}

/// bytes with the payload's checksum recomputed: a well-formed file whose content is wrong.
std::vector<std::uint8_t> resealed(std::vector<std::uint8_t> bytes) {
  const std::uint64_t h = hash_bytes(bytes.data() + 32, bytes.size() - 32);
  std::memcpy(bytes.data() + 24, &h, 8);
  return bytes;
}

std::size_t find(const std::vector<std::uint8_t>& bytes, const std::string& text) {
  const auto it = std::search(bytes.begin(), bytes.end(), text.begin(), text.end());
  return it == bytes.end() ? std::string::npos : std::size_t(it - bytes.begin());
}

bool says(const std::string& message, const std::string& part) {
  return message.find(part) != std::string::npos;
}

TEST(SaveLoad, BadFilesAreRefusedWithTheirReason) {
  const Scene scene = random_soup(300, 2);
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  const std::vector<std::uint8_t> good = accel.to_bytes();
  ASSERT_EQ(refusal(good), "loaded");
  for (std::size_t keep : {std::size_t(0), std::size_t(7), std::size_t(32), good.size() / 2,
                           good.size() - 1}) {
    const std::vector<std::uint8_t> cut(good.begin(), good.begin() + std::ptrdiff_t(keep));
    const std::string why = refusal(cut);
    EXPECT_TRUE(says(why, keep < 32 ? "not a saved hitscan scene" : "truncated")) << why;
  }
  std::vector<std::uint8_t> extended = good;
  extended.push_back(0);
  EXPECT_TRUE(says(refusal(extended), "extended"));
  std::vector<std::uint8_t> flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  EXPECT_TRUE(says(refusal(flipped), "checksum"));
  std::vector<std::uint8_t> magic = good;
  magic[0] = 'H';
  EXPECT_TRUE(says(refusal(magic), "not a saved hitscan scene"));
  std::vector<std::uint8_t> format = good;
  format[8] = 2;
  EXPECT_TRUE(says(refusal(format), "format version 2"));
  // Another library version, sealed with a valid checksum.
  std::vector<std::uint8_t> version = good;
  const std::size_t at = find(version, HITSCAN_VERSION_STRING);
  ASSERT_NE(at, std::string::npos);
  version[at] = '9';
  EXPECT_TRUE(says(refusal(resealed(version)), "saved by hitscan 9"));
  // A tree whose first child index points outside it, sealed: validate() refuses it. The
  // wide nodes follow their count (a u64) after the mesh and the figures.
  std::vector<std::uint8_t> tree = good;
  const std::uint32_t bad = 0xfffffff0u;
  const Accel reference = Accel::from_bytes(good.data(), good.size());
  std::size_t node0 = std::string::npos;
  for (std::size_t i = good.size() / 3; i + sizeof(WideNode<8>) < good.size(); ++i) {
    std::uint64_t count;
    std::memcpy(&count, good.data() + i, 8);
    if (count == std::uint64_t(reference.stats().extra.at("wide_nodes"))) {
      node0 = i + 8;
      break;
    }
  }
  ASSERT_NE(node0, std::string::npos);
  std::memcpy(tree.data() + node0 + offsetof(WideNode<8>, child), &bad, 4);
  EXPECT_TRUE(says(refusal(resealed(tree)), "not a valid tree")) << refusal(resealed(tree));
  // Another mesh.
  Scene other = scene;
  other.vertices[0] += 1;
  const Mesh other_mesh = other.mesh(), same_mesh = scene.mesh();
  EXPECT_TRUE(says(refusal(good, {&other_mesh}), "another mesh"));
  EXPECT_EQ(refusal(good, {&same_mesh}), "loaded");
}

TEST(SaveLoad, Files) {
  const Scene scene = random_soup(200, 5);
  const Accel accel = Accel::build(scene.mesh(), {"bvh2.binned"});
  const std::string path = ::testing::TempDir() + "hitscan_save_load_test.hsc";
  accel.save(path, "m");
  const Accel loaded = Accel::load(path);
  EXPECT_EQ(loaded.metadata(), "m");
  const Rays rays = random_rays(scene, 300, 2);
  EXPECT_TRUE(identical(intersect(accel, rays.view()), intersect(loaded, rays.view())));
  std::remove(path.c_str());
  try {
    Accel::load(path);
    ADD_FAILURE() << "a missing file loaded";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::io_error);
    EXPECT_TRUE(says(e.what(), path)) << e.what();
  }
  EXPECT_THROW(accel.save("/nonexistent-directory/x.hsc"), Error);
}

}  // namespace
}  // namespace hitscan::test
