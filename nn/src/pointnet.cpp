#include "ukmd/nn/pointnet.h"

#include "ukmd/autodiff/ops/elementwise.h"
#include "ukmd/autodiff/ops/linalg.h"
#include "ukmd/autodiff/ops/reduce.h"
#include "ukmd/engine/check.h"
#include "ukmd/nn/fused.h"
#include "ukmd/nn/state_io.h"

namespace ukmd::nn {

template <class T>
PointNetEncoder<T>::PointNetEncoder(const PointNetConfig& config, Rng& rng) : cfg_(config) {
  UKMD_CHECK(cfg_.in_channels > 0, "[nn] PointNetEncoder: in_channels must be positive");
  UKMD_CHECK(!cfg_.point_widths.empty(), "[nn] PointNetEncoder: point_widths is empty");
  UKMD_CHECK(cfg_.out_dim > 0, "[nn] PointNetEncoder: out_dim must be positive");
  UKMD_CHECK(cfg_.slope >= 0, "[nn] PointNetEncoder: slope must be >= 0, got " << cfg_.slope);
  const size_t L = cfg_.point_widths.size();
  int64_t width = cfg_.in_channels;
  for (size_t k = 0; k < L; ++k) {
    const std::string id = std::to_string(k + 1);
    point_.emplace_back("conv" + id, width, cfg_.point_widths[k], rng);
    width = cfg_.point_widths[k];
    if (k + 1 < L || cfg_.variant == PointNetVariant::kCode) point_bn_.emplace_back("bn" + id, width, cfg_.bn);
  }
  for (size_t k = 0; k < cfg_.head_widths.size(); ++k) {
    const std::string id = std::to_string(k + 1);
    head_.emplace_back("fc" + id, width, cfg_.head_widths[k], rng);
    width = cfg_.head_widths[k];
    head_bn_.emplace_back("fc_bn" + id, width, cfg_.bn);
  }
  out_ = Linear<T>("out", width, cfg_.out_dim, rng);
}

template <class T>
ad::Var<T> PointNetEncoder<T>::operator()(ad::Tape<T>& t, ad::Var<T> points, Mode mode, bool track_grad) {
  const ad::Shape& s = points.shape();
  UKMD_CHECK(s.rank == 3 && s[2] == cfg_.in_channels && s[1] >= 1,
             "[nn] PointNetEncoder: points must be [b, n, " << cfg_.in_channels << "], got " << s.str());
  const size_t L = point_.size();
  ad::Var<T> h = points;
  // One layer with BN and activation, fused or composed; pooled when `pool`.
  auto layer = [&](Linear<T>& lin, BatchNorm1d<T>& bn, bool pool) {
    ad::Var<T> W = use_param(t, lin.weight, track_grad), b = use_param(t, lin.bias, track_grad);
    ad::Var<T> gamma = use_param(t, bn.weight, track_grad), beta = use_param(t, bn.bias, track_grad);
    if (cfg_.fused)
      return pool ? dense_bn_lrelu_max(h, W, b, gamma, beta, mode, &bn.running, cfg_.slope, bn.opt)
                  : dense_bn_lrelu(h, W, b, gamma, beta, mode, &bn.running, cfg_.slope, bn.opt);
    ad::Var<T> y = ad::leaky_relu(batch_norm(ad::linear(h, W, b), gamma, beta, mode, &bn.running, bn.opt), cfg_.slope);
    return pool ? ad::max(y, 1).values : y;
  };
  for (size_t k = 0; k < L; ++k) {
    const bool last = k + 1 == L;
    if (last && cfg_.variant == PointNetVariant::kPaper) h = ad::max(point_[k](t, h, track_grad), 1).values;
    else h = layer(point_[k], point_bn_[k], last);
  }
  for (size_t k = 0; k < head_.size(); ++k) h = layer(head_[k], head_bn_[k], false);
  return out_(t, h, track_grad);
}

template <class T>
std::vector<ad::Parameter<T>*> PointNetEncoder<T>::parameters() {
  std::vector<ad::Parameter<T>*> p;
  for (size_t k = 0; k < point_.size(); ++k) {
    point_[k].collect(p);
    if (k < point_bn_.size()) point_bn_[k].collect(p);
  }
  for (size_t k = 0; k < head_.size(); ++k) head_[k].collect(p), head_bn_[k].collect(p);
  out_.collect(p);
  return p;
}

template <class T>
std::vector<StateEntry<T>> PointNetEncoder<T>::state() {
  std::vector<StateEntry<T>> s;
  for (size_t k = 0; k < point_.size(); ++k) {
    point_[k].collect(s);
    if (k < point_bn_.size()) point_bn_[k].collect(s);
  }
  for (size_t k = 0; k < head_.size(); ++k) head_[k].collect(s), head_bn_[k].collect(s);
  out_.collect(s);
  return s;
}

template <class T>
void PointNetEncoder<T>::save(const std::filesystem::path& path) {
  const std::vector<StateEntry<T>> s = state();
  save_state<T>(path, s);
}

template <class T>
void PointNetEncoder<T>::load(const std::filesystem::path& path) {
  const std::vector<StateEntry<T>> s = state();
  load_state<T>(path, s);
}

template <class T>
int64_t PointNetEncoder<T>::num_parameters() {
  int64_t n = 0;
  for (const ad::Parameter<T>* p : parameters()) n += p->numel();
  return n;
}

template <class T>
double PointNetEncoder<T>::forward_flops(const PointNetConfig& c, int64_t points) {
  double macs = 0;
  int64_t w = c.in_channels;
  for (int64_t pw : c.point_widths) macs += double(points) * double(w) * double(pw), w = pw;
  for (int64_t hw : c.head_widths) macs += double(w) * double(hw), w = hw;
  macs += double(w) * double(c.out_dim);
  return 2 * macs;
}

template class PointNetEncoder<float>;
template class PointNetEncoder<double>;

}  // namespace ukmd::nn
