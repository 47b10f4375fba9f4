// Geometry kernel throughput: Chamfer (single pair and batched, forward and forward+backward),
// nearest neighbours both ways on prepared clouds (the motion fits' kernel),
// the swept box penetration term, and this machine's measured FP32 FMA peak, the yardstick
// for "% of peak". Arguments are (size, batch, threads); the thread count is set through
// ukmd::set_num_threads, so every benchmark measures wall time (UseRealTime).
// Counters: items_per_second (point pairs, or point-box evaluations) and GFLOPS (8 flops per
// Chamfer point pair, the convention of peers/torch/bench_chamfer.py; FMA = 2 flops).
// GCC 12 reports -Wmaybe-uninitialized and -Wuninitialized inside its own AVX-512 intrinsics
// where Eigen's packets are inlined here (the _mm512_undefined_* pass-through operands, GCC bug
// 105593); it must be silenced before immintrin.h is first read, as in engine/src/chamfer.cpp.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <benchmark/benchmark.h>

#include <vector>

#include "ukmd/engine/chamfer.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/penetration.h"
#include "ukmd/engine/rng.h"

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

namespace {

ukmd::Points uniform_cloud(ukmd::Rng& rng, int64_t n) {
  ukmd::Points P(n, 3);
  for (int64_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) P(i, d) = static_cast<float>(rng.uniform());
  return P;
}

// B pairs of N x N points in [0, 1)^3, as peers/torch/bench_chamfer.py draws them.
struct ChamferProblem {
  ukmd::Points X, Y;
  std::vector<int64_t> off;
  ChamferProblem(int64_t n, int64_t b) {
    ukmd::Rng rng(0);
    X = uniform_cloud(rng, n * b);
    Y = uniform_cloud(rng, n * b);
    for (int64_t p = 0; p <= b; ++p) off.push_back(p * n);
  }
};

void set_counters(benchmark::State& state, double items, double flops) {
  state.SetItemsProcessed(static_cast<int64_t>(items) * static_cast<int64_t>(state.iterations()));
  state.counters["GFLOPS"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = static_cast<double>(ukmd::num_threads());
}

void chamfer_bench(benchmark::State& state, bool backward) {
  const int64_t n = state.range(0), b = state.range(1);
  ukmd::set_num_threads(static_cast<int>(state.range(2)));
  const ChamferProblem pb(n, b);
  ukmd::ChamferResult r;
  ukmd::ChamferWorkspace ws;
  ukmd::ChamferOptions opt;
  opt.path = ukmd::ChamferPath::Brute;
  const std::vector<float> g(static_cast<size_t>(b), 1.0f / static_cast<float>(b));
  ukmd::Points dX(pb.X.rows(), 3), dY(pb.Y.rows(), 3);
  for (auto _ : state) {
    ukmd::chamfer_forward(pb.X, pb.off, pb.Y, pb.off, r, opt, &ws);
    if (backward) {
      dX.setZero();
      dY.setZero();
      ukmd::chamfer_backward(pb.X, pb.off, pb.Y, pb.off, r, g, &dX, &dY);
      benchmark::DoNotOptimize(dX.data());
    }
    benchmark::DoNotOptimize(r.value.data());
    benchmark::ClobberMemory();
  }
  const double pairs = static_cast<double>(b * n * n);
  set_counters(state, pairs, 8.0 * pairs);
  state.SetLabel(ukmd::chamfer_best_isa());
}

void BM_Chamfer(benchmark::State& state) { chamfer_bench(state, false); }
void BM_ChamferFwdBwd(benchmark::State& state) { chamfer_bench(state, true); }

// The KD-tree path on a cloud big enough for Auto to choose it.
void BM_ChamferKdTree(benchmark::State& state) {
  const int64_t n = state.range(0);
  ukmd::set_num_threads(static_cast<int>(state.range(2)));
  const ChamferProblem pb(n, 1);
  ukmd::ChamferResult r;
  ukmd::ChamferWorkspace ws;
  ukmd::ChamferOptions opt;
  opt.path = ukmd::ChamferPath::KdTree;
  for (auto _ : state) {
    ukmd::chamfer_forward(pb.X, pb.off, pb.Y, pb.off, r, opt, &ws);
    benchmark::DoNotOptimize(r.value.data());
  }
  const double pairs = static_cast<double>(n) * static_cast<double>(n);
  set_counters(state, pairs, 8.0 * pairs);
}

void chamfer_args(benchmark::internal::Benchmark* b) {
  for (int64_t t : {1, 2}) {
    b->Args({1024, 1, t})->Args({2048, 1, t});
    b->Args({1024, 16, t})->Args({1024, 64, t});
  }
  b->UseRealTime()->Unit(benchmark::kMicrosecond);
}

// Nearest neighbours both ways on prepared clouds, one thread: the motion fits' kernel (each
// fit runs its pairs on one thread), two nearest() passes as a pair-epoch runs them for each
// of its moving and base clouds.
// The timed loop of the two nearest-neighbour benchmarks: Q -> T and T -> Q, n points each.
void nearest_both_ways(benchmark::State& state, const ukmd::NearestCloud& Q, const ukmd::NearestCloud& T) {
  const int64_t n = Q.count;
  std::vector<int32_t> qn(static_cast<size_t>(n)), tn(static_cast<size_t>(n));
  for (auto _ : state) {
    ukmd::nearest(Q, T, qn.data());
    ukmd::nearest(T, Q, tn.data());
    benchmark::DoNotOptimize(qn.data());
    benchmark::DoNotOptimize(tn.data());
  }
  const double pairs = static_cast<double>(n) * static_cast<double>(n);
  set_counters(state, pairs, 8.0 * pairs);
  state.SetLabel(ukmd::chamfer_best_isa());
}

void BM_NearestBothWays(benchmark::State& state) {
  const int64_t n = state.range(0);
  ukmd::set_num_threads(1);
  const ChamferProblem pb(n, 1);
  ukmd::NearestCloud Q, T;
  Q.resize(n), T.resize(n);
  for (int64_t i = 0; i < n; ++i) {  // centred on 0.5, as a pair's mean
    Q.set(i, pb.X(i, 0) - 0.5f, pb.X(i, 1) - 0.5f, pb.X(i, 2) - 0.5f);
    T.set(i, pb.Y(i, 0) - 0.5f, pb.Y(i, 1) - 0.5f, pb.Y(i, 2) - 0.5f);
  }
  nearest_both_ways(state, Q, T);
}
BENCHMARK(BM_NearestBothWays)->Arg(256)->Arg(512)->Arg(1024)->UseRealTime()->Unit(benchmark::kMicrosecond);

// The same on space-ordered clouds (NearestCloud::order_by_space, as the motion fits keep
// them): the same indices, from the target blocks that can hold a nearest point. Two clouds
// of the same shape (shape 0: uniform in a cube, as above; 1: a bent sheet, as a part's
// surface samples are), the query one shifted by `offset` thousandths of the shape's size.
void BM_NearestBothWaysOrdered(benchmark::State& state) {
  const int64_t n = state.range(0), shape = state.range(1);
  const float offset = float(state.range(2)) * 1e-3f;
  ukmd::set_num_threads(1);
  ukmd::Rng rng(0);
  auto cloud = [&](float shift) {
    ukmd::NearestCloud c;
    c.resize(n);
    for (int64_t i = 0; i < n; ++i) {
      const float u = float(rng.uniform(-1, 1)), v = float(rng.uniform(-1, 1)), w = float(rng.uniform(-1, 1));
      if (shape == 0) c.set(i, u + shift, v, w);
      else c.set(i, u + shift, 0.3f * u * u, v);
    }
    c.order_by_space(0);
    return c;
  };
  const ukmd::NearestCloud Q = cloud(offset), T = cloud(0.0f);
  nearest_both_ways(state, Q, T);
}
BENCHMARK(BM_NearestBothWaysOrdered)
    ->ArgsProduct({{256, 512, 1024}, {0, 1}, {0, 100}})
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

BENCHMARK(BM_Chamfer)->Apply(chamfer_args);
BENCHMARK(BM_ChamferFwdBwd)->Apply(chamfer_args);
BENCHMARK(BM_ChamferKdTree)->Args({65536, 1, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

// ---------------------------------------------------------------------------------------
// Swept box collision (§4.6 Col): J joints, 9 sweep fractions, P base points per joint, as in
// peers/torch/bench_boxsdf.py (which uses 8 steps and a different per-point loss); fwd+bwd
// computes gradients to the motion, the box and the points.
struct BoxProblem {
  ukmd::Points X;
  std::vector<int64_t> off;
  std::vector<ukmd::OrientedBox<float>> boxes;
  std::vector<ukmd::BoxMotion<float>> motions;
  BoxProblem(int64_t joints, int64_t points) {
    ukmd::Rng rng(0);
    X.resize(joints * points, 3);
    off.push_back(0);
    for (int64_t j = 0; j < joints; ++j) {
      const ukmd::Vec3T<float> a{float(rng.normal()), float(rng.normal()), float(rng.normal())};
      const ukmd::Vec3T<float> c{0.1f * float(rng.normal()), 0.1f * float(rng.normal()), 0.1f * float(rng.normal())};
      ukmd::OrientedBox<float> b{
          ukmd::rodrigues<float>(a, float(rng.uniform(-3, 3))), c + ukmd::Vec3T<float>(0.2f, 0.0f, 0.1f),
          ukmd::Vec3T<float>{float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.1, 0.3))}};
      boxes.push_back(b);
      motions.push_back({ukmd::MotionType::kRotation, a, c, float(rng.uniform(0.5, 1.5))});
      for (int64_t i = 0; i < points; ++i)
        for (int d = 0; d < 3; ++d) X(j * points + i, d) = b.c(d) + 0.5f * float(rng.uniform(-0.5, 0.5));
      off.push_back((j + 1) * points);
    }
  }
};

void box_bench(benchmark::State& state, bool backward) {
  const int64_t joints = state.range(0), points = state.range(1);
  ukmd::set_num_threads(static_cast<int>(state.range(2)));
  const BoxProblem pb(joints, points);
  const ukmd::SweepOptions<float> opt;
  std::vector<float> values(static_cast<size_t>(joints));
  std::vector<ukmd::MotionGrad<float>> grads(backward ? static_cast<size_t>(joints) : 0);
  ukmd::Points dX = ukmd::Points::Zero(pb.X.rows(), 3);
  for (auto _ : state) {
    ukmd::swept_collision_batch(pb.X, pb.off, pb.boxes, pb.motions, opt, values, grads, backward ? &dX : nullptr);
    benchmark::DoNotOptimize(values.data());
    benchmark::ClobberMemory();
  }
  const double evals = static_cast<double>(joints * points) * static_cast<double>(opt.fractions.size());
  set_counters(state, evals, 0.0);
  state.counters.erase("GFLOPS");
}
void BM_BoxPenetration(benchmark::State& state) { box_bench(state, false); }
void BM_BoxPenetrationFwdBwd(benchmark::State& state) { box_bench(state, true); }
BENCHMARK(BM_BoxPenetration)->Args({16, 1024, 1})->Args({16, 1024, 2})->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BoxPenetrationFwdBwd)
    ->Args({16, 1024, 1})
    ->Args({16, 1024, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

// ---------------------------------------------------------------------------------------
// FP32 FMA peak: 16 independent accumulator chains per thread (hides the 4-cycle latency on
// two FMA ports), the widest vectors compiled in. flops = 2 * lanes * chains * iterations.
constexpr int kChains = 16;

float fma_loop(int64_t iters) {
#if defined(__AVX512F__)
  __m512 acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = _mm512_set1_ps(1.0f + 1e-3f * static_cast<float>(i));
  const __m512 a = _mm512_set1_ps(0.999999f), c = _mm512_set1_ps(1e-7f);
  for (int64_t it = 0; it < iters; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < kChains; ++i) acc[i] = _mm512_fmadd_ps(acc[i], a, c);
  }
  __m512 s = acc[0];
  for (int i = 1; i < kChains; ++i) s = _mm512_add_ps(s, acc[i]);
  return _mm512_reduce_add_ps(s);
#elif defined(__AVX2__) && defined(__FMA__)
  __m256 acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = _mm256_set1_ps(1.0f + 1e-3f * static_cast<float>(i));
  const __m256 a = _mm256_set1_ps(0.999999f), c = _mm256_set1_ps(1e-7f);
  for (int64_t it = 0; it < iters; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < kChains; ++i) acc[i] = _mm256_fmadd_ps(acc[i], a, c);
  }
  __m256 s = acc[0];
  for (int i = 1; i < kChains; ++i) s = _mm256_add_ps(s, acc[i]);
  alignas(32) float o[8];
  _mm256_store_ps(o, s);
  return o[0] + o[7];
#else
  float acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = 1.0f + 1e-3f * static_cast<float>(i);
  for (int64_t it = 0; it < iters; ++it)
    for (int i = 0; i < kChains; ++i) acc[i] = acc[i] * 0.999999f + 1e-7f;
  float s = 0;
  for (float v : acc) s += v;
  return s;
#endif
}

constexpr int kFmaLanes =
#if defined(__AVX512F__)
    16;
#elif defined(__AVX2__) && defined(__FMA__)
    8;
#else
    1;
#endif

void BM_PeakFMA(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  ukmd::set_num_threads(threads);
  const int64_t iters = 2'000'000;
  std::vector<float> sink(static_cast<size_t>(threads));
  for (auto _ : state) {
    ukmd::parallel_for(0, threads, [&](int64_t t) { sink[static_cast<size_t>(t)] = fma_loop(iters); });
    benchmark::DoNotOptimize(sink.data());
  }
  const double flops = 2.0 * kFmaLanes * kChains * static_cast<double>(iters) * threads;
  set_counters(state, flops / 2, flops);
}
BENCHMARK(BM_PeakFMA)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
