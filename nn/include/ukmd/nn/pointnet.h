// PointNetEncoder: the UKMD joint encoder (pipeline/METHOD.md §5.1, xxh43/UKMD models.py
// JointEncoder). Input [b, n, 4]: xyz and a flag channel (0 moving part, 1 base part), raw
// coordinates. With the default config:
//   dense 4->64 + BN + LeakyReLU(0.2), 64->128 + BN + LReLU, 128->512 + BN + LReLU,
//   max over points -> [b, 512], dense 512->256 + BN + LReLU, dense 256->48.
// ⚠ P≠C (§5.1, G37): the released code follows the last point layer (128->512) with BN and
// LeakyReLU before the max; the paper supplement's table lists neither. The code's version is
// the default (PointNetVariant::kCode); kPaper drops BN and activation on that layer (and
// its BatchNorm parameters).
//
// UKMD never puts the encoder in eval mode (§5.1, G12); forward takes the Mode explicitly.
// With fused = true each point layer is one dense_bn_lrelu op and the last one is the
// pooled dense_bn_lrelu_max; fused = false records the layer-by-layer composition instead
// (ad::linear, batch_norm, ad::leaky_relu, ad::max over the points): the same function, kept
// as the oracle. The head and output layers are ad::linear (+ batch_norm + leaky_relu fused
// into dense_bn_lrelu for the head when fused).
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "ukmd/autodiff/tape.h"
#include "ukmd/engine/rng.h"
#include "ukmd/nn/layers.h"

namespace ukmd::nn {

enum class PointNetVariant {
  kCode,   // xxh43/UKMD models.py: BN + LeakyReLU after the last point layer (default)
  kPaper,  // paper supplement table: the last point layer is a plain dense map
};

struct PointNetConfig {
  int64_t in_channels = 4;
  std::vector<int64_t> point_widths = {64, 128, 512};  // per-point layers, the last is pooled
  std::vector<int64_t> head_widths = {256};            // dense + BN + LReLU after the pool
  int64_t out_dim = 48;                                // enc_dim
  double slope = 0.2;                                  // LeakyReLU negative slope
  PointNetVariant variant = PointNetVariant::kCode;
  BatchNormOptions bn = {};
  bool fused = true;
};

template <class T>
class PointNetEncoder {
 public:
  // Parameters are drawn from rng in layer order (conv1 .. convL, fc1 .. fcH, out), each
  // weight then bias, with PyTorch's default initialisation (layers.h).
  PointNetEncoder(const PointNetConfig& config, Rng& rng);

  // points [b, n, in_channels] -> [b, out_dim]. kTrain uses batch statistics (needs b*n > 1
  // for the point layers and b > 1 for the head) and updates the running statistics.
  // track_grad = false is the no_grad forward (encoding only): parameters enter the tape as
  // constants and no gradient buffers are allocated.
  ad::Var<T> operator()(ad::Tape<T>& t, ad::Var<T> points, Mode mode, bool track_grad = true);

  std::vector<ad::Parameter<T>*> parameters();
  // Parameters and BatchNorm running statistics, in a fixed order, for save/load.
  std::vector<StateEntry<T>> state();
  void save(const std::filesystem::path& path);
  void load(const std::filesystem::path& path);

  const PointNetConfig& config() const { return cfg_; }
  int64_t num_parameters();

  // Multiply-add flops (2 per MAC) of one forward pass of one item with `points` points,
  // counting the dense layers only (as the PyTorch peer benchmark does).
  static double forward_flops(const PointNetConfig& config, int64_t points);

 private:
  PointNetConfig cfg_;
  std::vector<Linear<T>> point_;          // conv1 .. convL
  std::vector<BatchNorm1d<T>> point_bn_;  // bn1 .. (L or L-1 for kPaper)
  std::vector<Linear<T>> head_;           // fc1 .. fcH
  std::vector<BatchNorm1d<T>> head_bn_;
  Linear<T> out_;
};

extern template class PointNetEncoder<float>;
extern template class PointNetEncoder<double>;

}  // namespace ukmd::nn
