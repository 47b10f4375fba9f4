// Optimisers over Parameters: Adam with PyTorch's semantics (betas 0.9/0.999, eps 1e-8,
// bias correction, no weight decay) and plain SGD with optional momentum. Parameters come in
// groups, each with its own learning rate. step() reads each parameter's accumulated grad;
// zero_grad() clears them. State (m, v, step count) belongs to the optimiser.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

template <class T>
struct ParamGroup {
  std::vector<Parameter<T>*> params;
  double lr = 1e-3;
};

struct AdamOptions {
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
};

template <class T>
class Adam {
 public:
  explicit Adam(std::vector<ParamGroup<T>> groups, AdamOptions opt = {});
  // One group: Adam<float> opt({&p, &q}, 0.05).
  Adam(std::vector<Parameter<T>*> params, double lr, AdamOptions opt = {})
      : Adam(std::vector<ParamGroup<T>>{ParamGroup<T>{std::move(params), lr}}, opt) {}
  void step();
  void zero_grad();
  void set_lr(size_t group, double lr) { groups_.at(group).lr = lr; }
  int64_t steps() const { return t_; }
  // Forget the moments and the step count (as a freshly built torch.optim.Adam).
  void reset();

 private:
  std::vector<ParamGroup<T>> groups_;
  AdamOptions opt_;
  std::vector<std::vector<T>> m_, v_;  // per parameter, in group order
  int64_t t_ = 0;
};

template <class T>
class SGD {
 public:
  explicit SGD(std::vector<ParamGroup<T>> groups, double momentum = 0);
  // One group: SGD<float> opt({&p, &q}, 0.1).
  SGD(std::vector<Parameter<T>*> params, double lr, double momentum = 0)
      : SGD(std::vector<ParamGroup<T>>{ParamGroup<T>{std::move(params), lr}}, momentum) {}
  void step();
  void zero_grad();

 private:
  std::vector<ParamGroup<T>> groups_;
  double momentum_;
  std::vector<std::vector<T>> buf_;
};

extern template class Adam<float>;
extern template class Adam<double>;
extern template class SGD<float>;
extern template class SGD<double>;

}  // namespace ukmd::ad
