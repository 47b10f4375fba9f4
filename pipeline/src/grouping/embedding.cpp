// §5 joint embedding: encoders, training and target sampling (embedding.h).
#include "ukmd/pipeline/grouping/embedding.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "ukmd/autodiff/ops.h"
#include "ukmd/autodiff/optim.h"
#include "ukmd/nn/pointnet.h"

namespace ukmd::pipeline {

struct JointEmbedding::Impl {
  EncoderTrainConfig cfg;
  int64_t n = 0, pts = 0;     // joints, points per joint input (2 * cfg.points)
  std::vector<float> inputs;  // n x pts x 4
  std::unique_ptr<nn::PointNetEncoder<float>> enc;
  ad::Parameter<float> alpha{"alpha", ad::Shape{1}, 1.0f};
  ad::Tape<float> tape;

  int64_t chunk() const {
    int64_t c = cfg.chunk;
    if (n % c == 1) c = c * 3 / 4;  // the reference's 64 -> 48 (no BN batch of one)
    return c;
  }

  // Codes [n, d] on the tape.
  ad::Var<float> encode_all(bool track) {
    std::vector<ad::Var<float>> parts;
    const int64_t c = chunk();
    for (int64_t b = 0; b < n; b += c) {
      const int64_t e = std::min(n, b + c);
      ad::Var<float> x = tape.constant(ad::Shape{e - b, pts, 4}, inputs.data() + b * pts * 4);
      parts.push_back((*enc)(tape, x, nn::Mode::kTrain, track));
    }
    return parts.size() == 1 ? parts[0] : ad::concat<float>(std::span<const ad::Var<float>>(parts), 0);
  }
};

JointEmbedding::JointEmbedding(const EncoderTrainConfig& cfg, std::span<const Joint> joints, Rng& rng)
    : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.cfg = cfg;
  I.n = static_cast<int64_t>(joints.size());
  if (I.n < 2) throw std::invalid_argument("[pipeline] the embedding needs at least 2 joints");
  I.pts = 2 * int64_t(cfg.points);
  I.inputs.assign(size_t(I.n * I.pts * 4), 0.0f);
  for (int64_t j = 0; j < I.n; ++j) {
    const Joint& J = joints[size_t(j)];
    float* dst = I.inputs.data() + j * I.pts * 4;
    for (int64_t k = 0; k < I.pts; ++k) {
      const bool base = k >= cfg.points;
      const Points& P = base ? J.base_pc : J.mov_pc;
      const int64_t r = (base ? k - cfg.points : k) % std::max<int64_t>(1, P.rows());
      for (int a = 0; a < 3; ++a) dst[k * 4 + a] = P.rows() ? P(r, a) : 0.0f;
      dst[k * 4 + 3] = base ? 1.0f : 0.0f;
    }
  }
  nn::PointNetConfig pc;
  pc.out_dim = cfg.enc_dim;
  pc.variant = cfg.paper_variant ? nn::PointNetVariant::kPaper : nn::PointNetVariant::kCode;
  I.enc = std::make_unique<nn::PointNetEncoder<float>>(pc, rng);
}

JointEmbedding::~JointEmbedding() = default;

Codes JointEmbedding::encode() {
  Impl& I = *impl_;
  I.tape.clear();
  ad::Var<float> E = I.encode_all(false);
  const int64_t d = E.shape()[1];
  Codes out(I.n, d);
  std::copy(E.data(), E.data() + I.n * d, out.data());
  I.tape.clear();
  return out;
}

double JointEmbedding::train(std::span<const int32_t> sources, std::span<const std::vector<int32_t>> targets,
                             std::span<const std::vector<float>> errors) {
  Impl& I = *impl_;
  std::vector<ad::Parameter<float>*> params = I.enc->parameters();
  params.push_back(&I.alpha);
  ad::Adam<float> opt({{params, I.cfg.lr}});
  double last = 0;
  const size_t ns = sources.size();
  for (int ep = 0; ep < I.cfg.epochs; ++ep) {
    for (size_t b = 0; b < ns; b += size_t(I.cfg.batch)) {
      const size_t e = std::min(ns, b + size_t(I.cfg.batch));
      std::vector<int32_t> is, it;
      std::vector<float> err;
      std::vector<float> w;  // 1 / (#batch sources * k_s): the mean of per-source means
      for (size_t i = b; i < e; ++i)
        for (size_t k = 0; k < targets[i].size(); ++k) {
          is.push_back(sources[i]);
          it.push_back(targets[i][k]);
          err.push_back(errors[i][k]);
          w.push_back(1.0f / float((e - b) * targets[i].size()));
        }
      if (is.empty()) continue;
      I.tape.clear();
      opt.zero_grad();
      ad::Var<float> E = I.encode_all(true);
      ad::Var<float> Es = ad::index_select<float>(E, 0, is), Et = ad::index_select<float>(E, 0, it);
      const int64_t m = int64_t(is.size());
      ad::Var<float> d2 = ad::sum(ad::square(Es - Et), 1);
      ad::Var<float> dist = ad::sqrt(ad::add_scalar(d2, 1e-12));
      ad::Var<float> a = I.tape.param(I.alpha);
      ad::Var<float> errv = I.tape.constant(ad::Shape{m}, err.data());
      ad::Var<float> wv = I.tape.constant(ad::Shape{m}, w.data());
      ad::Var<float> loss = ad::sum(ad::abs(errv - a * dist) * wv);
      last = double(loss.data()[0]);
      I.tape.backward(loss);
      opt.step();
    }
  }
  I.tape.clear();
  return last;
}

double JointEmbedding::alpha() const { return double(impl_->alpha.value[0]); }
void JointEmbedding::set_alpha(double a) { impl_->alpha.value[0] = float(a); }
void JointEmbedding::save(const std::filesystem::path& path) { impl_->enc->save(path); }
void JointEmbedding::load(const std::filesystem::path& path) { impl_->enc->load(path); }

std::vector<int32_t> sample_targets(const Codes& codes, int32_t source, std::span<const int32_t> cluster, int k,
                                    bool greedy, SamplingWeights mode, double temperature, Rng& rng) {
  const size_t n = cluster.size();
  std::vector<double> p(n);
  for (size_t i = 0; i < n; ++i) {
    const double d = double((codes.row(source) - codes.row(cluster[i])).norm());
    p[i] = mode == SamplingWeights::kSoftmaxExp ? std::exp(std::exp(-d / temperature)) : std::exp(-d);
  }
  const size_t kk = std::min(n, size_t(std::max(0, k)));
  std::vector<int32_t> out;
  if (greedy) {
    std::vector<size_t> order(n);
    std::iota(order.begin(), order.end(), size_t(0));
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p[a] > p[b]; });
    for (size_t i = 0; i < kk; ++i) out.push_back(cluster[order[i]]);
    return out;
  }
  std::vector<char> taken(n, 0);
  for (size_t draw = 0; draw < kk; ++draw) {
    double total = 0;
    for (size_t i = 0; i < n; ++i)
      if (!taken[i]) total += p[i];
    const double u = rng.uniform() * total;
    double acc = 0;
    size_t pick = n;
    for (size_t i = 0; i < n; ++i) {
      if (taken[i]) continue;
      acc += p[i];
      pick = i;
      if (u < acc) break;
    }
    taken[pick] = 1;
    out.push_back(cluster[pick]);
  }
  return out;
}

}  // namespace ukmd::pipeline
