// Renderer.
//   BM_Render/<N>: one N x N frame (2 x 2 samples per pixel) of a cabinet-like scene: a static
//     body of 20 boxes, a hinged door swung open, a 40k-triangle sphere standing in for a dense
//     part mesh and the hinge axis arrow; the Embree scene is built inside the timed call, as
//     every real frame does. Items = pixels. Real time (parallel_for over rows).
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "ukmd/engine/box.h"
#include "ukmd/engine/bvh.h"
#include "ukmd/engine/render.h"

namespace {

ukmd::Mesh box_mesh(const ukmd::Vec3f& lo, const ukmd::Vec3f& hi) { return ukmd::box_mesh(ukmd::aabb_as_box(lo, hi)); }

// Latitude/longitude sphere with 2 n^2 triangles.
ukmd::Mesh sphere_mesh(const ukmd::Vec3f& c, float r, int n) {
  ukmd::Mesh m;
  m.V.resize((n + 1) * n, 3);
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j < n; ++j) {
      const float th = std::numbers::pi_v<float> * float(i) / float(n),
                  ph = 2 * std::numbers::pi_v<float> * float(j) / float(n);
      m.V.row(i * n + j) << c.x() + r * std::sin(th) * std::cos(ph), c.y() + r * std::cos(th),
          c.z() + r * std::sin(th) * std::sin(ph);
    }
  m.F.resize(2 * n * n, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * n + j, b = i * n + (j + 1) % n, c2 = (i + 1) * n + j, d = (i + 1) * n + (j + 1) % n;
      m.F.row(2 * (i * n + j)) << a, c2, b;
      m.F.row(2 * (i * n + j) + 1) << b, c2, d;
    }
  return m;
}

void BM_Render(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  ukmd::EmbreeDevice device;
  std::vector<ukmd::SceneMesh> scene;
  for (int k = 0; k < 20; ++k) {
    const float y = -0.5f + 0.05f * float(k);
    scene.push_back({box_mesh({-0.5f, y, -0.3f}, {0.5f, y + 0.045f, 0.3f}), ukmd::kColorStatic});
  }
  const ukmd::Articulation hinge{ukmd::Articulation::Kind::kRotation, ukmd::Vec3f::UnitY(),
                                 ukmd::Vec3f(-0.5f, 0.0f, 0.36f), -1.5f, 0.0f};
  scene.push_back(
      {ukmd::articulate(box_mesh({-0.5f, -0.5f, 0.32f}, {0.5f, 0.5f, 0.36f}), hinge, -0.7f), ukmd::kColorMoving});
  scene.push_back({sphere_mesh({0.0f, 0.75f, 0.0f}, 0.25f, 141), ukmd::kColorMoving});
  scene.push_back(ukmd::axis_arrow(hinge, ukmd::bounding_box(scene[0].mesh)));
  ukmd::RenderOptions opt;
  opt.width = opt.height = n;
  for (auto _ : state) {
    ukmd::Image img = ukmd::render(device, scene, opt);
    benchmark::DoNotOptimize(img.rgb.data());
  }
  state.SetItemsProcessed(state.iterations() * int64_t(n) * n);
}
BENCHMARK(BM_Render)->Arg(128)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
