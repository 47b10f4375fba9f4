// Adam step throughput and tape overhead.
//   BM_AdamStep/<n>/<threads>: one Adam step over one flat float parameter of n values (grad preset),
//     as the peer bench_adam.py times torch.optim.Adam.step(). bytes/s counts the minimal
//     traffic of a fused kernel: read p, g, m, v and write p, m, v = 28 B per value.
//   BM_TapeNode/<nodes>: record `nodes` small elementwise ops ([4] floats) on a cleared tape;
//     time per node is the tape overhead. BM_TapeNodeBackward also runs backward.
#include <benchmark/benchmark.h>

#include "ukmd/autodiff/ops.h"
#include "ukmd/autodiff/optim.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"

using namespace ukmd;

static void BM_AdamStep(benchmark::State& state) {
  const int64_t n = state.range(0);
  set_num_threads(static_cast<int>(state.range(1)));
  ad::Parameter<float> p("p", {n});
  Rng rng(0);
  for (int64_t i = 0; i < n; ++i) {
    p.value[i] = float(rng.normal());
    p.grad[i] = float(rng.normal());
  }
  ad::Adam<float> opt({{{&p}, 1e-3}});
  for (auto _ : state) {
    opt.step();
    benchmark::DoNotOptimize(p.value.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetBytesProcessed(state.iterations() * n * 28);
}
BENCHMARK(BM_AdamStep)->ArgsProduct({{1000, 100000, 10000000}, {1, 2}})->UseRealTime()->Unit(benchmark::kMicrosecond);

static void tape_nodes(benchmark::State& state, bool with_backward) {
  const int64_t nodes = state.range(0);
  ad::Parameter<float> x("x", {4}, 0.5f);
  ad::Tape<float> t;
  for (auto _ : state) {
    t.clear();
    ad::Var<float> y = t.param(x);
    for (int64_t k = 1; k < nodes; ++k) y = ad::mul_scalar(y, 0.999);
    if (with_backward) {
      const float seed[4] = {1, 1, 1, 1};
      t.backward(y, seed);
    }
    benchmark::DoNotOptimize(y.data());
  }
  state.SetItemsProcessed(state.iterations() * nodes);
  // Seconds per node (printed with an SI prefix, e.g. 23n = 23 ns).
  state.counters["s_per_node"] =
      benchmark::Counter(double(nodes), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
static void BM_TapeNode(benchmark::State& state) { tape_nodes(state, false); }
static void BM_TapeNodeBackward(benchmark::State& state) { tape_nodes(state, true); }
BENCHMARK(BM_TapeNode)->Arg(1000)->Arg(100000);
BENCHMARK(BM_TapeNodeBackward)->Arg(1000)->Arg(100000);
