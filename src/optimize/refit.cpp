#include "optimize/refit.hpp"

namespace hitscan {

namespace {

Aabb triangle_box(const Mesh& mesh, std::uint32_t prim) {
  const auto verts = mesh.vertices();
  Aabb box;
  for (std::uint32_t v : mesh.faces()[prim]) box.extend(verts[v]);
  return box;
}

constexpr std::size_t grain = 1024;  // nodes or blocks per work item

}  // namespace

namespace {

// Leaf boxes from box_of(prim), in parallel; then the inner nodes in one backward pass.
template <typename BoxOf>
void refit_bvh2(Bvh2& bvh, const BoxOf& box_of, ThreadPool& pool, unsigned threads) {
  pool.parallel_for(bvh.nodes.size(), grain, threads, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      Bvh2Node& n = bvh.nodes[i];
      if (!n.is_leaf()) continue;
      n.box = Aabb{};
      for (std::uint32_t k = n.index; k < n.index + n.count; ++k)
        n.box.extend(box_of(bvh.prim_ids[k]));
    }
  });
  for (std::size_t i = bvh.nodes.size(); i-- > 0;) {
    Bvh2Node& n = bvh.nodes[i];
    if (n.is_leaf()) continue;
    n.box = bvh.nodes[i + 1].box;
    n.box.extend(bvh.nodes[n.index].box);
  }
}

}  // namespace

void refit(Bvh2& bvh, const Mesh& mesh, ThreadPool& pool, unsigned threads) {
  refit_bvh2(bvh, [&](std::uint32_t prim) { return triangle_box(mesh, prim); }, pool, threads);
}

void refit(Bvh2& bvh, std::span<const Aabb> prim_boxes, ThreadPool& pool, unsigned threads) {
  refit_bvh2(bvh, [&](std::uint32_t prim) { return prim_boxes[prim]; }, pool, threads);
}

template <int N>
void refit(BvhN<N>& bvh, const Mesh& mesh, std::span<const Triangle> tris, ThreadPool& pool,
           unsigned threads) {
  pool.parallel_for(bvh.blocks.size(), grain, threads, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      Tri4& block = bvh.blocks[i];
      for (int lane = 0; lane < 4; ++lane) {
        if (block.id[lane] == wide_padding_id) continue;  // stays NaN: never hit
        const Triangle& t = tris[block.id[lane]];
        const Vec3f v[3] = {t.p0, t.p1, t.p2};
        for (int vert = 0; vert < 3; ++vert)
          for (int a = 0; a < 3; ++a) block.p[vert][a][lane] = v[vert][a];
      }
    }
  });
  const auto set_slot = [](WideNode<N>& node, int k, const Aabb& box) {
    for (int a = 0; a < 3; ++a) node.lo[a][k] = box.lo[a], node.hi[a][k] = box.hi[a];
  };
  pool.parallel_for(bvh.nodes.size(), grain, threads, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      WideNode<N>& node = bvh.nodes[i];
      for (int k = 0; k < N; ++k) {
        if (node.blocks[k] == 0) continue;  // an inner or unused slot
        Aabb box;
        for (std::uint32_t blk = node.child[k]; blk < node.child[k] + node.blocks[k]; ++blk)
          for (int lane = 0; lane < 4; ++lane)
            if (bvh.blocks[blk].id[lane] != wide_padding_id)
              box.extend(triangle_box(mesh, bvh.blocks[blk].id[lane]));
        set_slot(node, k, box);
      }
    }
  });
  // Inner slots: a used slot without blocks. A child node follows its parent in the array.
  const auto node_box = [&](const WideNode<N>& node) {
    Aabb box;
    for (int k = 0; k < N; ++k)
      if (node.used(k)) box.extend(node.box(k));
    return box;
  };
  for (std::size_t i = bvh.nodes.size(); i-- > 0;) {
    WideNode<N>& node = bvh.nodes[i];
    for (int k = 0; k < N; ++k)
      if (node.blocks[k] == 0 && node.used(k)) set_slot(node, k, node_box(bvh.nodes[node.child[k]]));
  }
  if (!bvh.nodes.empty()) bvh.root_box = node_box(bvh.nodes[0]);
}

template void refit<4>(BvhN<4>&, const Mesh&, std::span<const Triangle>, ThreadPool&, unsigned);
template void refit<8>(BvhN<8>&, const Mesh&, std::span<const Triangle>, ThreadPool&, unsigned);

}  // namespace hitscan
