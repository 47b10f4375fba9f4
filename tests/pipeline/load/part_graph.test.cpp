#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "ukmd/engine/bvh.h"
#include "ukmd/pipeline/load/part_graph.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd::pipeline;
using ukmd::Mesh;
using ukmd::Vec3f;

namespace {
PartGraph make_graph(int n, std::initializer_list<std::pair<int, int>> edges) {
  PartGraph g(n);
  for (auto [a, b] : edges) g.add_edge(a, b);
  return g;
}
std::vector<const Mesh*> ptrs(const std::vector<Mesh>& m) {
  std::vector<const Mesh*> v;
  for (const Mesh& x : m) v.push_back(&x);
  return v;
}
}  // namespace

TEST_CASE("articulation points of paths, stars, cycles and forests") {
  CHECK(articulation_points(make_graph(4, {{0, 1}, {1, 2}, {2, 3}})) == std::vector<int32_t>{1, 2});
  CHECK(articulation_points(make_graph(4, {{0, 1}, {0, 2}, {0, 3}})) == std::vector<int32_t>{0});
  CHECK(articulation_points(make_graph(4, {{0, 1}, {1, 2}, {2, 3}, {3, 0}})).empty());
  // A triangle with a tail on each of two corners, plus a separate edge.
  CHECK(articulation_points(make_graph(7, {{0, 1}, {1, 2}, {2, 0}, {0, 3}, {1, 4}, {5, 6}})) ==
        std::vector<int32_t>{0, 1});
  PartGraph g = make_graph(3, {{0, 1}});
  g.add_edge(1, 0);  // idempotent
  CHECK(g.num_edges() == 1);
  CHECK(g.has_isolated());
  CHECK_THROWS_AS(g.add_edge(1, 1), std::invalid_argument);
}

TEST_CASE("root_free_components returns the floating parts a vertex carries") {
  // 0 (root) - 1 - 2 - 3, and 1 - 4 ; 4 is root.
  const PartGraph g = make_graph(5, {{0, 1}, {1, 2}, {2, 3}, {1, 4}});
  const std::vector<bool> root = {true, false, false, false, true};
  CHECK(root_free_components(g, 1, root) == std::vector<int32_t>{2, 3});
  CHECK(root_free_components(g, 2, root) == std::vector<int32_t>{3});
  CHECK(root_free_components(g, 0, root).empty());  // its only side holds root 4
}

TEST_CASE("geometric graph: close pairs joined, a lone part falls back to its nearest later part") {
  std::vector<Mesh> m = {box_mesh({0, 0, 0}, {1, 1, 1}), box_mesh({1.02f, 0, 0}, {2, 1, 1}),
                         box_mesh({5, 0, 0}, {6, 1, 1}), box_mesh({2.5f, 0, 0}, {3, 1, 1})};
  const auto p = ptrs(m);
  std::vector<double> d;
  const PartGraph g = geometric_part_graph(p, 4096, 0.1, true, false, ukmd::Rng(3), &d);
  CHECK(g.has_edge(0, 1));
  CHECK(g.has_edge(2, 3));  // part 2 (alone) -> nearest among j > 2, i.e. 3
  CHECK_FALSE(g.has_edge(1, 3));
  CHECK(g.num_edges() == 2);
  CHECK(d[0 * 4 + 1] < 0.1);
  CHECK(d[2 * 4 + 3] == doctest::Approx(2.0).epsilon(0.05));
  // The last part never gets the parity fallback: alone at the end it stays isolated.
  std::vector<Mesh> m2 = {box_mesh({0, 0, 0}, {1, 1, 1}), box_mesh({1.01f, 0, 0}, {2, 1, 1}),
                          box_mesh({9, 0, 0}, {10, 1, 1})};
  const PartGraph g2 = geometric_part_graph(ptrs(m2), 2048, 0.1, true, false, ukmd::Rng(3));
  CHECK(g2.has_isolated());
  const PartGraph g3 = geometric_part_graph(ptrs(m2), 2048, 0.1, false, /*fallback_all=*/true, ukmd::Rng(3));
  CHECK_FALSE(g3.has_isolated());
  CHECK(g3.has_edge(2, 1));
}

TEST_CASE("mesh_min_distance is exact on boxes and agrees with the engine's BVH distance") {
  const Mesh a = box_mesh({0, 0, 0}, {1, 1, 1});
  CHECK(mesh_min_distance(a, box_mesh({1.3f, 0.2f, 0.2f}, {2, 0.8f, 0.8f})) == doctest::Approx(0.3).epsilon(1e-5));
  CHECK(mesh_min_distance(a, box_mesh({1.3f, 1.4f, 0}, {2, 2, 1})) == doctest::Approx(0.5).epsilon(1e-5));
  CHECK(mesh_min_distance(a, box_mesh({0.5f, 0.5f, 0.5f}, {2, 2, 2})) == 0.0);  // crossing
  CHECK(std::isinf(mesh_min_distance(a, box_mesh({3, 0, 0}, {4, 1, 1}), 0.0, 0.05)));
  // A rotated box against the engine (Embree BVH) distance.
  Mesh b = box_mesh({1.5f, 0.1f, 0.1f}, {2.1f, 0.7f, 0.9f});
  rotate_mesh(b, ukmd::Vec3d(0.3, 1, 0.2), ukmd::Vec3d(1.8, 0.4, 0.5), 0.7);
  ukmd::EmbreeDevice dev;
  const ukmd::TriangleBvh ba(dev, a), bb(dev, b);
  const double ref = std::sqrt(ukmd::mesh_distance(ba, bb).sq_dist);
  CHECK(mesh_min_distance(a, b) == doctest::Approx(ref).epsilon(1e-4));
}

TEST_CASE("SSTK graph: direct contacts, then component linking within max_conn_dist") {
  // 0 and 1 touch; 2 is 0.03 from 1 (linked as the closest pair of two components); 3 is far.
  std::vector<Mesh> m = {box_mesh({0, 0, 0}, {1, 1, 1}), box_mesh({1, 0, 0}, {2, 1, 1}),
                         box_mesh({2.03f, 0, 0}, {3, 1, 1}), box_mesh({5, 0, 0}, {6, 1, 1})};
  const std::vector<std::string> names = {"a", "b", "c", "d"};
  const PartGraph g = sstk_part_graph(ptrs(m), names, SstkParams{});
  CHECK(g.has_edge(0, 1));
  CHECK(g.has_edge(1, 2));
  CHECK_FALSE(g.has_edge(0, 2));
  CHECK(g.adj[3].empty());
  const std::vector<std::string> unknown = {"a", "unknown", "c", "d"};
  CHECK(sstk_part_graph(ptrs(m), unknown, SstkParams{}).num_edges() == 0);
}
