// Layers as small structs that own their Parameters (value and gradient outside the tape) and
// apply the nn ops to a tape. Initialisation is PyTorch's default, drawn from an explicit Rng:
// Linear/Conv1d weight kaiming_uniform(a = sqrt(5)), i.e. U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
// bias U(-1/sqrt(fan_in), 1/sqrt(fan_in)); BatchNorm gamma = 1, beta = 0, running mean 0 and
// variance 1. Values are drawn weight first (row-major [out, in]), then bias.
//
// Conv1d with kernel 1 is Linear over channels-last features [b, n, c] (see dense.h).
// A layer is used by one thread at a time; its forward on a tape in training mode updates
// BatchNorm running statistics in place.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ukmd/autodiff/tape.h"
#include "ukmd/engine/rng.h"
#include "ukmd/nn/batch_norm.h"

namespace ukmd::nn {

// A named tensor of a model's state (parameter or buffer) for save and load; data points
// at shape.numel() values owned by the model.
template <class T>
struct StateEntry {
  std::string name;
  ad::Shape shape;
  T* data = nullptr;
};

// Fills p with U(-bound, bound) in index order.
template <class T>
void init_uniform(ad::Parameter<T>& p, double bound, Rng& rng);

template <class T>
struct Linear {
  std::string name;
  int64_t in = 0, out = 0;
  ad::Parameter<T> weight;  // [out, in]
  ad::Parameter<T> bias;    // [out]

  Linear() = default;
  Linear(const std::string& layer_name, int64_t in_features, int64_t out_features, Rng& rng);
  // x [..., in] -> [..., out].
  ad::Var<T> operator()(ad::Tape<T>& t, ad::Var<T> x);
  void collect(std::vector<ad::Parameter<T>*>& params);
  void collect(std::vector<StateEntry<T>>& state);
};

// Pointwise (kernel-1) Conv1d on channels-last [b, n, c]: the same layer.
template <class T>
using Conv1d = Linear<T>;

template <class T>
struct BatchNorm1d {
  std::string name;
  BatchNormOptions opt;
  ad::Parameter<T> weight;  // gamma [c]
  ad::Parameter<T> bias;    // beta [c]
  BatchNormStats<T> running;

  BatchNorm1d() = default;
  BatchNorm1d(const std::string& layer_name, int64_t channels, BatchNormOptions options = {});
  int64_t channels() const { return weight.numel(); }
  // x [..., c] -> [..., c]; kTrain normalises with batch statistics and updates running.
  ad::Var<T> operator()(ad::Tape<T>& t, ad::Var<T> x, Mode mode);
  void collect(std::vector<ad::Parameter<T>*>& params);
  void collect(std::vector<StateEntry<T>>& state);  // weight, bias, running_mean, running_var
};

}  // namespace ukmd::nn
