// Layers as small structs that own their Parameters (value and gradient outside the tape) and
// apply the nn ops to a tape. Initialisation is PyTorch's default, drawn from an explicit Rng:
// Linear/Conv1d weight kaiming_uniform(a = sqrt(5)), i.e. U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
// bias U(-1/sqrt(fan_in), 1/sqrt(fan_in)); BatchNorm gamma = 1, beta = 0, running mean 0 and
// variance 1. Values are drawn weight first (row-major [out, in]), then bias.
//
// Features are channels-last: a point cloud's features are [b, n, c] (PyTorch's Conv1d sees
// [b, c, n]), so Conv1d with kernel 1 is Linear applied to rows of length c (ad::linear).
// Weights keep PyTorch's [out, in] layout (Conv1d's [out, in, 1] holds the same values in
// the same order), so they can be copied from a state_dict as they are.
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

// p on the tape: in place with its gradient (track_grad), or as a constant copy.
template <class T>
ad::Var<T> use_param(ad::Tape<T>& t, ad::Parameter<T>& p, bool track_grad) {
  return track_grad ? t.param(p) : t.constant(p.shape, p.value.data());
}

template <class T>
struct Linear {
  std::string name;
  int64_t in = 0, out = 0;
  ad::Parameter<T> weight;  // [out, in]
  ad::Parameter<T> bias;    // [out]

  Linear() = default;
  Linear(const std::string& layer_name, int64_t in_features, int64_t out_features, Rng& rng);
  // x [..., in] -> [..., out] = x W^T + b (ad::linear). track_grad = false enters the
  // parameters as constants (copies), so nothing upstream of them records a gradient.
  ad::Var<T> operator()(ad::Tape<T>& t, ad::Var<T> x, bool track_grad = true);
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
  ad::Var<T> operator()(ad::Tape<T>& t, ad::Var<T> x, Mode mode, bool track_grad = true);
  void collect(std::vector<ad::Parameter<T>*>& params);
  void collect(std::vector<StateEntry<T>>& state);  // weight, bias, running_mean, running_var
};

}  // namespace ukmd::nn
