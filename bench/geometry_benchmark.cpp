// Geometry kernels of the engine.
//   BM_KdTreeBuild/<n>: build a nanoflann KD-tree over n uniform points in [-1, 1]^3.
//   BM_KdTreeNearest/<n>: nearest-neighbour queries of n points against a tree of n points
//     (batch, parallel_for over queries). Items = queries.
//   BM_KdTreeRadius/<n>: radius queries (r = 0.05) of 1024 points against a tree of n points.
//   BM_EmbreeClosestPoint/<F>: closest surface points of 10000 queries within +-20% of the
//     surface of an F-triangle unit sphere (lat/long grid), batch over queries. Items = queries.
//   BM_EmbreeBuild/<F>: TriangleBvh construction for the same mesh.
//   BM_MinVolumeBox/<n>: min_volume_box of n surface samples of a rotated box (few hull
//     vertices, the usual case) and BM_MinVolumeBoxSphere/<n> of n points on a sphere (every
//     point on the hull, the worst case).
//   BM_YAlignedBox/<n>, BM_PointComponents/<n>, BM_SampleSurface/<n> for the other part-level
//     steps of joint construction.
#include <benchmark/benchmark.h>

#include <cmath>

#include <Eigen/Geometry>

#include "ukmd/engine/box.h"
#include "ukmd/engine/bvh.h"
#include "ukmd/engine/components.h"
#include "ukmd/engine/kdtree.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/sampling.h"

namespace {

ukmd::Points uniform_points(int64_t n, uint64_t seed) {
  ukmd::Rng rng(seed);
  ukmd::Points X(n, 3);
  for (int64_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) X(i, d) = float(rng.uniform(-1, 1));
  return X;
}

// Unit sphere as a longitude/latitude grid with about `faces` triangles.
ukmd::Mesh sphere_mesh(int64_t faces) {
  const int n = std::max(4, int(std::sqrt(double(faces) / 2)));
  ukmd::Mesh m;
  m.V.resize((n + 1) * (n + 1), 3);
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      const double th = M_PI * i / n, ph = 2 * M_PI * j / n;
      m.V.row(i * (n + 1) + j) << float(std::sin(th) * std::cos(ph)), float(std::cos(th)),
          float(std::sin(th) * std::sin(ph));
    }
  m.F.resize(2 * n * n, 3);
  int f = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * (n + 1) + j, b = a + 1, c = a + n + 1, d = c + 1;
      m.F.row(f++) << a, c, b;
      m.F.row(f++) << b, c, d;
    }
  return m;
}

ukmd::Mesh rotated_box_mesh(uint64_t seed) {
  ukmd::Rng rng(seed);
  ukmd::Box box;
  box.R = Eigen::Quaternionf{float(rng.normal()), float(rng.normal()), float(rng.normal()), float(rng.normal())}
              .normalized()
              .toRotationMatrix();
  box.z = ukmd::Vec3f(0.2f, 0.5f, 0.9f);
  return ukmd::box_mesh(box);
}

void BM_KdTreeBuild(benchmark::State& state) {
  const ukmd::Points X = uniform_points(state.range(0), 1);
  for (auto _ : state) {
    ukmd::KdTree tree(X);
    benchmark::DoNotOptimize(tree.size());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_KdTreeBuild)->Arg(1024)->Arg(16384)->Arg(131072)->Unit(benchmark::kMicrosecond);

void BM_KdTreeNearest(benchmark::State& state) {
  const ukmd::Points X = uniform_points(state.range(0), 1), Q = uniform_points(state.range(0), 2);
  const ukmd::KdTree tree(X);
  Eigen::VectorXi idx;
  Eigen::VectorXf sq;
  for (auto _ : state) {
    tree.nearest(Q, idx, sq);
    benchmark::DoNotOptimize(sq.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_KdTreeNearest)->Arg(1024)->Arg(16384)->Arg(131072)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_KdTreeRadius(benchmark::State& state) {
  const ukmd::Points X = uniform_points(state.range(0), 1), Q = uniform_points(1024, 2);
  const ukmd::KdTree tree(X);
  std::vector<ukmd::Neighbor> hits;
  for (auto _ : state) {
    size_t total = 0;
    for (int64_t i = 0; i < Q.rows(); ++i) {
      tree.radius(Q.row(i).transpose(), 0.05f, hits, false);
      total += hits.size();
    }
    benchmark::DoNotOptimize(total);
  }
  state.SetItemsProcessed(state.iterations() * Q.rows());
}
BENCHMARK(BM_KdTreeRadius)->Arg(1024)->Arg(16384)->Arg(131072)->Unit(benchmark::kMicrosecond);

void BM_EmbreeBuild(benchmark::State& state) {
  const ukmd::EmbreeDevice device;
  const ukmd::Mesh m = sphere_mesh(state.range(0));
  for (auto _ : state) {
    ukmd::TriangleBvh bvh(device, m);
    benchmark::DoNotOptimize(&bvh);
  }
  state.SetItemsProcessed(state.iterations() * m.F.rows());
}
BENCHMARK(BM_EmbreeBuild)->Arg(4096)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_EmbreeClosestPoint(benchmark::State& state) {
  const ukmd::EmbreeDevice device;
  const ukmd::Mesh m = sphere_mesh(state.range(0));
  const ukmd::TriangleBvh bvh(device, m);
  // Queries within +-20% of the surface, as for chamfer/penetration targets near a part.
  ukmd::Points P = uniform_points(10000, 3);
  ukmd::Rng rng(8);
  for (int64_t i = 0; i < P.rows(); ++i) P.row(i) = P.row(i).normalized() * float(rng.uniform(0.8, 1.2));
  Eigen::VectorXf sq;
  Eigen::VectorXi face;
  for (auto _ : state) {
    bvh.closest_points(P, sq, face);
    benchmark::DoNotOptimize(sq.data());
  }
  state.SetItemsProcessed(state.iterations() * P.rows());
  state.counters["faces"] = double(m.F.rows());
}
BENCHMARK(BM_EmbreeClosestPoint)->Arg(1024)->Arg(4096)->Arg(16384)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_MinVolumeBox(benchmark::State& state) {
  ukmd::Rng rng(4);
  const ukmd::Points X = ukmd::sample_surface(rotated_box_mesh(5), state.range(0), rng);
  for (auto _ : state) benchmark::DoNotOptimize(ukmd::min_volume_box(X).z);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_MinVolumeBox)->Arg(1024)->Arg(4096)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_MinVolumeBoxSphere(benchmark::State& state) {
  ukmd::Points X = uniform_points(state.range(0), 6);
  X.rowwise().normalize();
  for (auto _ : state) benchmark::DoNotOptimize(ukmd::min_volume_box(X).z);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_MinVolumeBoxSphere)->Arg(1024)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_YAlignedBox(benchmark::State& state) {
  ukmd::Rng rng(4);
  const ukmd::Points X = ukmd::sample_surface(rotated_box_mesh(5), state.range(0), rng);
  for (auto _ : state) benchmark::DoNotOptimize(ukmd::y_aligned_box(X).z);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_YAlignedBox)->Arg(1024)->Unit(benchmark::kMicrosecond);

void BM_PointComponents(benchmark::State& state) {
  ukmd::Rng rng(4);
  const ukmd::Points X = ukmd::sample_surface(rotated_box_mesh(5), state.range(0), rng);
  for (auto _ : state) benchmark::DoNotOptimize(ukmd::count_point_components(X));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_PointComponents)->Arg(1024)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_SampleSurface(benchmark::State& state) {
  const ukmd::Mesh m = sphere_mesh(4096);
  ukmd::Rng rng(7);
  for (auto _ : state) benchmark::DoNotOptimize(ukmd::sample_surface(m, state.range(0), rng).data());
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_SampleSurface)->Arg(1024)->Arg(4096)->Unit(benchmark::kMicrosecond);

}  // namespace
