// PointNet joint encoder (pipeline/METHOD.md §5.1, code variant: BN + LeakyReLU after conv3), the
// counterpart of /work/shared/peers/torch/bench_pointnet.py ("ukmd" variant).
//   BM_PointNetForward/B/N/threads:   training-mode forward (batch statistics) without
//                                     gradients, as the peer's torch.no_grad() forward.
//   BM_PointNetTrainStep/B/N/threads: forward + MSE to a fixed random [B, 48] target +
//                                     backward + Adam (lr 1e-3), as the peer's train_step.
// GFLOPS counts the dense layers' multiply-adds x 2 only, F per forward and 3F per train
// step, exactly as the peer counts. Threads are set with ukmd::set_num_threads, so every
// benchmark measures wall time (UseRealTime).
#include <benchmark/benchmark.h>

#include <vector>

#include "ukmd/autodiff/optim.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"
#include "ukmd/nn/loss.h"
#include "ukmd/nn/pointnet.h"

namespace {

using ukmd::nn::PointNetConfig;
using ukmd::nn::PointNetEncoder;

std::vector<float> random_points(int64_t b, int64_t n, ukmd::Rng& rng) {
  std::vector<float> x(b * n * 4);
  for (int64_t i = 0; i < b * n; ++i) {
    for (int k = 0; k < 3; ++k) x[i * 4 + k] = static_cast<float>(rng.normal());
    x[i * 4 + 3] = i % n < n / 2 ? 0.0f : 1.0f;  // moving points, then base points
  }
  return x;
}

void BM_PointNetForward(benchmark::State& state) {
  const int64_t b = state.range(0), n = state.range(1);
  ukmd::set_num_threads(static_cast<int>(state.range(2)));
  ukmd::Rng rng(0);
  const PointNetConfig cfg;
  PointNetEncoder<float> enc(cfg, rng);
  const std::vector<float> x = random_points(b, n, rng);
  ukmd::ad::Tape<float> t;
  for (auto _ : state) {
    t.clear();
    auto y = enc(t, t.constant({b, n, 4}, x.data()), ukmd::nn::Mode::kTrain, /*track_grad=*/false);
    benchmark::DoNotOptimize(y.data()[0]);
  }
  const double flops = PointNetEncoder<float>::forward_flops(cfg, n) * double(b);
  state.counters["GFLOPS"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.SetItemsProcessed(state.iterations() * b);
}

void BM_PointNetTrainStep(benchmark::State& state) {
  const int64_t b = state.range(0), n = state.range(1);
  ukmd::set_num_threads(static_cast<int>(state.range(2)));
  ukmd::Rng rng(0);
  const PointNetConfig cfg;
  PointNetEncoder<float> enc(cfg, rng);
  const std::vector<float> x = random_points(b, n, rng);
  std::vector<float> target(b * cfg.out_dim);
  for (float& v : target) v = static_cast<float>(rng.normal());
  ukmd::ad::Adam<float> opt({{enc.parameters(), 1e-3}});
  ukmd::ad::Tape<float> t;
  for (auto _ : state) {
    t.clear();
    opt.zero_grad();
    auto y = enc(t, t.constant({b, n, 4}, x.data()), ukmd::nn::Mode::kTrain);
    auto loss = ukmd::nn::mse_loss(y, t.constant({b, cfg.out_dim}, target.data()));
    t.backward(loss);
    opt.step();
    benchmark::DoNotOptimize(loss.item());
  }
  const double flops = 3 * PointNetEncoder<float>::forward_flops(cfg, n) * double(b);
  state.counters["GFLOPS"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.SetItemsProcessed(state.iterations() * b);
}

void pointnet_args(benchmark::internal::Benchmark* bm) {
  for (int64_t n : {1024, 2048})
    for (int64_t b : {16, 64}) bm->Args({b, n, 2});
  bm->Args({16, 2048, 1});
  bm->UseRealTime()->Unit(benchmark::kMillisecond);
}

}  // namespace

BENCHMARK(BM_PointNetForward)->Apply(pointnet_args);
BENCHMARK(BM_PointNetTrainStep)->Apply(pointnet_args);
