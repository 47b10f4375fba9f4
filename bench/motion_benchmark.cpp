// Motion optimisation cost (pipeline/METHOD.md §4, §9).
//   BM_MotionProxy/800: the peer's problem (/work/shared/peers/torch/bench_motion.py): one group,
//     a 1024-point slab part and k = 5 targets rotated about a hinge near +Y by 0.2..1.0 rad,
//     resampled; axis, centre and angles optimised on the mean Chamfer alone (every prior off,
//     alignment and deformers frozen), Adam lr 0.008, 800 epochs from axis = true + N(0, 0.3),
//     centre = true + N(0, 0.05). Same distribution as the peer, our own seeded generator.
//     Counters: final_chamfer (mean_k CD, unnormalised, the peer's "final loss"), axis errors.
//   BM_MotionHingeRun/800: one init of the full §4.6 loss (door + cabinet, 1024 points per
//     cloud, k = 5, moving and base Chamfers, all priors, alignment, deformers).
//   BM_MotionGroup_<Hinge|Slider>_<Paper|Fast>: the whole fit of one group (pre-alignment,
//     every init, selection), 1024 points, k = 5.
// Threads: the process default (OMP_NUM_THREADS); UseRealTime throughout.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "../tests/pipeline/motion_fixture.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/motion/motion.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

struct Proxy {
  MotionJoint source;
  std::vector<MotionJoint> targets;
  Vec3f axis, centre, axis0, centre0;
};

Proxy make_proxy(uint64_t seed) {
  Rng g(seed);
  auto part = [&]() {
    Points P(1024, 3);
    for (int i = 0; i < 1024; ++i)
      P.row(i) = Vec3f(float(g.uniform()) * 0.6f + 0.05f, float(g.uniform()) * 0.3f - 0.15f,
                       float(g.uniform()) * 0.05f - 0.025f)
                     .transpose();
    return P;
  };
  Proxy p;
  p.axis = (Vec3f(0, 1, 0) + 0.1f * Vec3f(float(g.normal()), float(g.normal()), float(g.normal()))).normalized();
  p.centre = 0.1f * Vec3f(float(g.normal()), float(g.normal()), float(g.normal()));
  Points src = part();
  src.rowwise() += p.centre.transpose();
  p.source = make_motion_joint(src, Points(0, 3));
  for (int k = 0; k < 5; ++k) {
    const float a = 0.2f + 0.2f * float(k);
    const Mat3f R = test::rod(p.axis, a);
    Points t = part();
    for (int i = 0; i < 1024; ++i) t.row(i) = (R * t.row(i).transpose() + p.centre).transpose();
    p.targets.push_back(make_motion_joint(t, Points(0, 3)));
  }
  p.axis0 = p.axis + 0.3f * Vec3f(float(g.normal()), float(g.normal()), float(g.normal()));
  p.centre0 = p.centre + 0.05f * Vec3f(float(g.normal()), float(g.normal()), float(g.normal()));
  return p;
}

void BM_MotionProxy(benchmark::State& state) {
  const Proxy p = make_proxy(0);
  std::vector<const MotionJoint*> tp;
  for (const auto& t : p.targets) tp.push_back(&t);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  cfg.terms = MotionTerms{false, false, false, false, false, false};
  cfg.free = MotionFreedoms{false, false, false};
  cfg.epochs = int(state.range(0));
  MotionFit f;
  for (auto _ : state) {
    f = fit_motion_run(p.source, tp, p.axis0, p.centre0, cfg);
    benchmark::DoNotOptimize(f.group_loss);
  }
  double cd = 0;  // undo the 1/|z_t|^2 normalisation: the peer's plain mean Chamfer
  for (size_t i = 0; i < tp.size(); ++i) cd += f.pair_loss[i] * tp[i]->moving_box.z.squaredNorm();
  state.counters["final_chamfer"] = cd / double(tp.size());
  state.counters["axis_err0_deg"] = test::axis_error_deg(p.axis0, p.axis);
  state.counters["axis_err_deg"] = test::axis_error_deg(f.axis, p.axis);
  state.counters["threads"] = num_threads();
  state.SetItemsProcessed(state.iterations() * cfg.epochs * 5);  // pair-epochs
}
BENCHMARK(BM_MotionProxy)->Arg(800)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);

test::Synthetic door(int points) {
  test::SynthOptions o;
  o.points = points;
  return test::make_synthetic(o);
}

void BM_MotionHingeRun(benchmark::State& state) {
  const test::Synthetic s = door(1024);
  std::vector<const MotionJoint*> tp;
  for (size_t i = 1; i < s.joints.size(); ++i) tp.push_back(&s.joints[i]);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  cfg.epochs = int(state.range(0));
  MotionFit f;
  for (auto _ : state) {
    f = fit_motion_run(s.joints[0], tp, Vec3f(0.1f, 1, 0.05f).normalized(), s.pivot + Vec3f(0.03f, 0, 0.02f), cfg);
    benchmark::DoNotOptimize(f.group_loss);
  }
  state.counters["final_loss"] = f.group_loss;
  state.counters["axis_err_deg"] = test::axis_error_deg(f.axis, s.axis);
  state.counters["threads"] = num_threads();
  state.SetItemsProcessed(state.iterations() * cfg.epochs * 5);
}
BENCHMARK(BM_MotionHingeRun)->Arg(800)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(2);

void group_fit(benchmark::State& state, bool hinge, MotionProfile profile) {
  test::SynthOptions o;
  o.points = 1024, o.hinge = hinge;
  const test::Synthetic s = test::make_synthetic(o);
  MotionGroup g;
  for (int i = 1; i < int(s.joints.size()); ++i) g.targets.push_back(i);
  const MotionConfig cfg = MotionConfig::make(hinge ? MotionType::kRotation : MotionType::kTranslation, profile);
  std::vector<MotionFit> f;
  MotionStats st;
  for (auto _ : state) {
    st = MotionStats{};
    f = fit_motion(s.joints, std::span<const MotionGroup>(&g, 1), cfg, &st);
    benchmark::DoNotOptimize(f[0].group_loss);
  }
  state.counters["E_g"] = f[0].group_loss;
  state.counters["axis_err_deg"] = test::axis_error_deg(f[0].axis, s.axis);
  state.counters["pair_epochs"] = double(st.pair_epochs);
  state.counters["coarse_pair_epochs"] = double(st.coarse_pair_epochs);
  state.counters["prealign_steps"] = double(st.prealign_steps);
  state.counters["threads"] = num_threads();
}
void BM_MotionGroup_Hinge_Paper(benchmark::State& s) { group_fit(s, true, MotionProfile::Paper); }
void BM_MotionGroup_Hinge_Fast(benchmark::State& s) { group_fit(s, true, MotionProfile::Fast); }
void BM_MotionGroup_Slider_Paper(benchmark::State& s) { group_fit(s, false, MotionProfile::Paper); }
void BM_MotionGroup_Slider_Fast(benchmark::State& s) { group_fit(s, false, MotionProfile::Fast); }
BENCHMARK(BM_MotionGroup_Hinge_Paper)->UseRealTime()->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MotionGroup_Hinge_Fast)->UseRealTime()->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MotionGroup_Slider_Paper)->UseRealTime()->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MotionGroup_Slider_Fast)->UseRealTime()->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
