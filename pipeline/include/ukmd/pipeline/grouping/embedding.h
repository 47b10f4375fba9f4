// Joint embedding of the iterative stage (METHOD.md §5.1, §5.3, §5.4): one PointNet encoder
// (nn/pointnet.h) per motion type maps a joint to a 48-d code; its distances, scaled by a
// trainable alpha, are fitted to the motion errors err_st = 1000 L_st of the last iteration,
// and the targets of the next iteration are sampled by code distance among the source's
// cluster members.
// Encoder input per joint: [first `points` rows of M with flag 0; first `points` rows of B
// with flag 1], raw world coordinates, #2points x 4. BatchNorm always uses batch statistics
// (never eval mode, G12) over chunks of `chunk` joints in global index order (chunk * 3/4 when
// N mod chunk == 1, as the reference's 64/48).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/load/joint.h"

namespace ukmd::pipeline {

// G8 target sampling weights (§5.3).
enum class SamplingWeights : uint8_t {
  kSoftmaxExp,  // [C] p = softmax(exp(-d / temperature))
  kExp,         // [P] p proportional to exp(-d)
};

// §5.1, §5.4 encoder training (one encoder per motion type, G10).
struct EncoderTrainConfig {
  int epochs = 150;            // encoding_training_max_epoch [C]
  double lr = 0.04;            // encoding_training_learning_rate [C], [S]
  int batch = 16;              // sources per Adam step [C]
  int chunk = 64;              // encode chunk (BN batch statistics), global index order [C]
  int points = 1024;           // points per cloud fed to the encoder (M and B each) [C]
  bool paper_variant = false;  // G37: [S] table without BN + LReLU after the last point layer
  int enc_dim = 48;            // [C], [P]
};

// Codes of N joints, N x enc_dim row-major.
using Codes = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class JointEmbedding {
 public:
  // Parameters drawn from rng (PyTorch's default init); alpha = 1.
  JointEmbedding(const EncoderTrainConfig& cfg, std::span<const Joint> joints, Rng& rng);
  ~JointEmbedding();
  JointEmbedding(const JointEmbedding&) = delete;
  JointEmbedding& operator=(const JointEmbedding&) = delete;

  // Codes of every joint (no gradient; BN batch statistics per chunk).
  Codes encode();
  // §5.4: a fresh Adam (lr) over the encoder and alpha, `epochs` epochs; each step re-encodes
  // every joint and takes the mean over `batch` sources of
  //   (1/k) sum_t | err[s][t] - alpha |E(s) - E(t)| |.
  // sources[i] has targets[i] (k each) and errors[i] (k each, 1000 L_st). Returns the last loss.
  double train(std::span<const int32_t> sources, std::span<const std::vector<int32_t>> targets,
               std::span<const std::vector<float>> errors);

  double alpha() const;
  void set_alpha(double a);
  void save(const std::filesystem::path& path);  // encoder parameters and BN statistics
  void load(const std::filesystem::path& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// §5.3 target choice among cluster members: d_i = |E(s) - E(t_i)|, weights by `mode`
// (softmax(exp(-d / temperature)) [C] or exp(-d) [P]); greedy takes the k most probable
// (smallest d, lower index on ties), otherwise k draws without replacement (sequential
// renormalisation) from rng. Returns indices into `cluster`'s joints (global indices).
std::vector<int32_t> sample_targets(const Codes& codes, int32_t source, std::span<const int32_t> cluster, int k,
                                    bool greedy, SamplingWeights mode, double temperature, Rng& rng);

}  // namespace ukmd::pipeline
