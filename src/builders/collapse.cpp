#include "builders/collapse.hpp"

#include <algorithm>
#include <limits>
#include <vector>

#include "geometry/macros.hpp"

namespace hitscan {

namespace {

template <int N>
class Collapser {
 public:
  Collapser(const Bvh2& bvh, std::span<const Triangle> tris, std::uint32_t max_leaf_size)
      : bvh_(bvh), tris_(tris), merge_limit_(std::min(4u, max_leaf_size)) {}

  BvhN<N> run() {
    if (bvh_.nodes.empty()) return std::move(out_);
    count_subtrees();
    compute_costs();
    out_.root_box = bvh_.nodes[0].box;
    out_.nodes.reserve(bvh_.nodes.size() / (N - 1) + 1);
    out_.blocks.reserve(bvh_.prim_ids.size() / 2 + 1);
    if (one_slot_leaf(0)) {  // a single leaf still gets a root node, as one child
      out_.nodes.emplace_back(empty_node());
      set_slot(0, 0, 0);
    } else {
      emit(0);
    }
    return std::move(out_);
  }

 private:
  static WideNode<N> empty_node() {
    WideNode<N> n{};
    const float inf = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < N; ++k) n.lo[a][k] = inf, n.hi[a][k] = -inf;
    return n;
  }

  // first_[b], count_[b]: the prim_ids range of binary subtree b (each subtree owns a
  // contiguous range, as every BVH2 builder here lays them out).
  void count_subtrees() {
    first_.assign(bvh_.nodes.size(), 0);
    count_.assign(bvh_.nodes.size(), 0);
    for (std::size_t i = bvh_.nodes.size(); i-- > 0;) {  // children follow their parent
      const Bvh2Node& n = bvh_.nodes[i];
      if (n.is_leaf()) {
        first_[i] = n.index, count_[i] = n.count;
      } else {
        first_[i] = std::min(first_[i + 1], first_[n.index]);
        count_[i] = count_[i + 1] + count_[n.index];
      }
    }
  }

  // A subtree may become one leaf when it is a binary leaf or holds at most merge_limit_
  // references (their ids are then gathered from the binary leaves below it).
  bool may_be_leaf(std::uint32_t b) const {
    return bvh_.nodes[b].is_leaf() || count_[b] <= merge_limit_;
  }
  std::uint32_t left(std::uint32_t b) const { return b + 1; }
  std::uint32_t right(std::uint32_t b) const { return bvh_.nodes[b].index; }

  // The SAH-optimal collapse (after Ylitie, Karras and Laine 2017): cost_[b * N + i - 1] is
  // the least expected cost (times the root's area) of subtree b in at most i slots of its
  // parent, i = 1..N. One slot holds b as a leaf (area * blocks * C_block: a Tri4 block
  // costs one test however many of its lanes are used) or as a wide node (area * C_node plus
  // the best split of its N slots among its two children); i slots may also hold the best
  // split of i slots between b's children. Bottom up: children follow their parent.
  // The choices are not stored (N floats per binary node are enough); emit()
  // recomputes the arg-min from the children's costs, which gives the same answer.
  void compute_costs() {
    constexpr float inf = std::numeric_limits<float>::infinity();
    cost_.assign(bvh_.nodes.size() * N, inf);
    for (std::size_t i = bvh_.nodes.size(); i-- > 0;) {
      const auto b = static_cast<std::uint32_t>(i);
      const float area = bvh_.nodes[b].box.half_area();
      float* c = &cost_[std::size_t(b) * N];
      const float as_leaf = may_be_leaf(b) ? area * wide_block_cost * float(blocks_of(count_[b])) : inf;
      if (bvh_.nodes[b].is_leaf()) {
        for (int s = 0; s < N; ++s) c[s] = as_leaf;
        continue;
      }
      const float as_node = area * wide_node_cost + split_cost(b, N);
      c[0] = std::min(as_leaf, as_node);
      for (int s = 2; s <= N; ++s) c[s - 1] = std::min(c[s - 2], split_cost(b, s));
    }
  }
  static std::uint32_t blocks_of(std::uint32_t count) { return (count + 3u) / 4u; }
  float cost(std::uint32_t b, int slots) const { return cost_[std::size_t(b) * N + std::size_t(slots - 1)]; }
  // The least cost of `slots` slots shared by b's children, and the left child's share.
  float split_cost(std::uint32_t b, int slots, int* left_slots = nullptr) const {
    float best = std::numeric_limits<float>::infinity();
    for (int k = 1; k < slots; ++k) {
      const float c = cost(left(b), k) + cost(right(b), slots - k);
      if (c < best) {
        best = c;
        if (left_slots) *left_slots = k;
      }
    }
    return best;
  }
  // Whether subtree b in one slot is a leaf rather than a wide node.
  bool one_slot_leaf(std::uint32_t b) const {
    if (bvh_.nodes[b].is_leaf()) return true;
    if (!may_be_leaf(b)) return false;
    const float area = bvh_.nodes[b].box.half_area();
    return area * wide_block_cost * float(blocks_of(count_[b])) <=
           area * wide_node_cost + split_cost(b, N);
  }
  // The subtrees that fill at most `slots` slots for subtree b, in tree order.
  void gather(std::uint32_t b, int slots, std::uint32_t* kids, int& count) const {
    if (slots > 1 && !bvh_.nodes[b].is_leaf()) {
      int k = 0;
      const float split = split_cost(b, slots, &k);
      // Split only when strictly cheaper: where the costs tie, b kept whole uses fewer slots.
      if (split < cost(b, 1)) {
        gather(left(b), k, kids, count);
        gather(right(b), slots - k, kids, count);
        return;
      }
    }
    kids[count++] = b;
  }

  // Emits the wide node for binary inner node b and, depth first, its subtrees.
  std::uint32_t emit(std::uint32_t b) {
    const std::uint32_t index = static_cast<std::uint32_t>(out_.nodes.size());
    out_.nodes.emplace_back(empty_node());
    std::uint32_t kids[N];
    int count = 0, k = 0;
    split_cost(b, N, &k);
    gather(left(b), k, kids, count);
    gather(right(b), N - k, kids, count);
    for (int s = 0; s < count; ++s) set_slot(index, s, kids[s]);
    return index;
  }

  void set_slot(std::uint32_t node, int k, std::uint32_t b) {
    const Bvh2Node& n = bvh_.nodes[b];
    {
      WideNode<N>& w = out_.nodes[node];
      for (int a = 0; a < 3; ++a) w.lo[a][k] = n.box.lo[a], w.hi[a][k] = n.box.hi[a];
    }
    if (!one_slot_leaf(b)) {
      const std::uint32_t child = emit(b);  // may reallocate out_.nodes
      out_.nodes[node].child[k] = child;
      out_.nodes[node].blocks[k] = 0;
      return;
    }
    // A merged subtree of a spatial-split tree can reference one triangle from two of its
    // leaves: one lane is enough. (A binary leaf never holds a triangle twice.)
    ids_.assign(bvh_.prim_ids.begin() + first_[b], bvh_.prim_ids.begin() + first_[b] + count_[b]);
    if (!n.is_leaf()) {  // at most merge_limit_ ids: a quadratic, order-keeping pass
      std::size_t kept = 0;
      for (std::size_t j = 0; j < ids_.size(); ++j)
        if (std::find(ids_.begin(), ids_.begin() + std::ptrdiff_t(kept), ids_[j]) ==
            ids_.begin() + std::ptrdiff_t(kept))
          ids_[kept++] = ids_[j];
      ids_.resize(kept);
    }
    const std::uint32_t first = static_cast<std::uint32_t>(out_.blocks.size());
    const std::uint32_t prims = static_cast<std::uint32_t>(ids_.size()), count = (prims + 3u) / 4u;
    HITSCAN_ASSERT(count <= std::numeric_limits<std::uint16_t>::max());
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (std::uint32_t blk = 0; blk < count; ++blk) {
      Tri4 t;
      for (int lane = 0; lane < 4; ++lane) {
        const std::uint32_t j = blk * 4 + std::uint32_t(lane);
        const bool real = j < prims;
        const std::uint32_t id = real ? ids_[j] : wide_padding_id;
        const Vec3f v[3] = {real ? tris_[id].p0 : Vec3f{nan, nan, nan},
                            real ? tris_[id].p1 : Vec3f{nan, nan, nan},
                            real ? tris_[id].p2 : Vec3f{nan, nan, nan}};
        for (int vert = 0; vert < 3; ++vert)
          for (int a = 0; a < 3; ++a) t.p[vert][a][lane] = v[vert][a];
        t.id[lane] = id;
      }
      out_.blocks.push_back(t);
    }
    out_.nodes[node].child[k] = first;
    out_.nodes[node].blocks[k] = static_cast<std::uint16_t>(count);
  }

  const Bvh2& bvh_;
  std::span<const Triangle> tris_;
  std::uint32_t merge_limit_;
  std::vector<std::uint32_t> first_, count_;
  std::vector<float> cost_;  // [b * N + slots - 1], see compute_costs
  std::vector<std::uint32_t> ids_;  // scratch: the triangles of the leaf being emitted
  BvhN<N> out_;
};

}  // namespace

template <int N>
BvhN<N> collapse_to_wide(const Bvh2& bvh, std::span<const Triangle> tris,
                         std::uint32_t max_leaf_size) {
  return Collapser<N>(bvh, tris, max_leaf_size).run();
}

template BvhN<4> collapse_to_wide<4>(const Bvh2&, std::span<const Triangle>, std::uint32_t);
template BvhN<8> collapse_to_wide<8>(const Bvh2&, std::span<const Triangle>, std::uint32_t);

}  // namespace hitscan
