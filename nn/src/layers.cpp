#include "ukmd/nn/layers.h"

#include <cmath>

#include "ukmd/engine/check.h"
#include "ukmd/autodiff/ops/linalg.h"

namespace ukmd::nn {

template <class T>
void init_uniform(ad::Parameter<T>& p, double bound, Rng& rng) {
  for (T& v : p.value) v = static_cast<T>(rng.uniform(-bound, bound));
}

template <class T>
Linear<T>::Linear(const std::string& layer_name, int64_t in_features, int64_t out_features, Rng& rng)
    : name(layer_name),
      in(in_features),
      out(out_features),
      weight(layer_name + ".weight", ad::Shape({out_features, in_features})),
      bias(layer_name + ".bias", ad::Shape({out_features})) {
  UKMD_CHECK(in_features > 0 && out_features > 0,
             "[nn] Linear '" << name << "': sizes must be positive, got " << in_features << " -> " << out_features);
  // kaiming_uniform(a = sqrt(5)): gain sqrt(2 / (1 + 5)), bound gain sqrt(3 / fan_in) = 1/sqrt(fan_in).
  const double bound = 1.0 / std::sqrt(double(in_features));
  init_uniform(weight, bound, rng);
  init_uniform(bias, bound, rng);
}

template <class T>
ad::Var<T> Linear<T>::operator()(ad::Tape<T>& t, ad::Var<T> x, bool track_grad) {
  return ad::linear(x, use_param(t, weight, track_grad), use_param(t, bias, track_grad));
}

template <class T>
void Linear<T>::collect(std::vector<ad::Parameter<T>*>& params) {
  params.push_back(&weight);
  params.push_back(&bias);
}

template <class T>
void Linear<T>::collect(std::vector<StateEntry<T>>& state) {
  state.push_back({weight.name, weight.shape, weight.value.data()});
  state.push_back({bias.name, bias.shape, bias.value.data()});
}

template <class T>
BatchNorm1d<T>::BatchNorm1d(const std::string& layer_name, int64_t c, BatchNormOptions options)
    : name(layer_name),
      opt(options),
      weight(layer_name + ".weight", ad::Shape({c}), T(1)),
      bias(layer_name + ".bias", ad::Shape({c}), T(0)),
      running(c) {
  UKMD_CHECK(c > 0, "[nn] BatchNorm1d '" << name << "': channels must be positive, got " << c);
}

template <class T>
ad::Var<T> BatchNorm1d<T>::operator()(ad::Tape<T>& t, ad::Var<T> x, Mode mode, bool track_grad) {
  return batch_norm(x, use_param(t, weight, track_grad), use_param(t, bias, track_grad), mode, &running, opt);
}

template <class T>
void BatchNorm1d<T>::collect(std::vector<ad::Parameter<T>*>& params) {
  params.push_back(&weight);
  params.push_back(&bias);
}

template <class T>
void BatchNorm1d<T>::collect(std::vector<StateEntry<T>>& state) {
  state.push_back({weight.name, weight.shape, weight.value.data()});
  state.push_back({bias.name, bias.shape, bias.value.data()});
  state.push_back({name + ".running_mean", weight.shape, running.mean.data()});
  state.push_back({name + ".running_var", weight.shape, running.var.data()});
}

template void init_uniform(ad::Parameter<float>&, double, Rng&);
template void init_uniform(ad::Parameter<double>&, double, Rng&);
template struct Linear<float>;
template struct Linear<double>;
template struct BatchNorm1d<float>;
template struct BatchNorm1d<double>;

}  // namespace ukmd::nn
