// Checkpoints: what each finished stage of a run leaves in <out>/checkpoints, so a killed run
// resumes where it stopped. Each is written by one function here and read back by its twin;
// the run itself reloads what it just wrote through the reader, so a resumed run and an
// uninterrupted one hold the same bits.
//   config.json         {input, config{...}}                      (checkpointed_run, run.h)
//   grouping.json       {n, distance[n*n], clusters[n][m], epochs}
//   it<i>_<type>.json   {joints[n]: {iteration, group_loss, axis[3], pivot[3], group[],
//                        values[], errors[], local[]?, reconstruction[]?}, alpha?,
//                        encoder_loss?} (local: validation |l_t|; reconstruction: its
//                        1000 L_rec; each absent in checkpoints that predate it)
// Nothing in a checkpoint is trusted: a reader refuses text that does not fit the run (another
// run's, or damaged: bad JSON, a missing key, a wrong kind, a count or index that does not fit
// n joints) with an InputError naming the file and what is wrong.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "ukmd/pipeline/grouping/grouping.h"
#include "ukmd/pipeline/resolve/resolve.h"
#include "ukmd/pipeline/run/run_config.h"

namespace ukmd::pipeline {

// The run a config checkpoint describes: its input folder and its whole configuration.
struct RunCheckpoint {
  std::filesystem::path input;
  RunConfig config;
};
std::string run_checkpoint_json(const RunCheckpoint& r);
RunCheckpoint parse_run_checkpoint(std::string_view text, const std::string& file);

std::string grouping_checkpoint_json(const Grouping& g);
// `n`: the run's joint count; a grouping of another count is refused.
Grouping parse_grouping_checkpoint(std::string_view text, int32_t n, const std::string& file);

// One motion stage: an annotation per joint, and the encoder's state after the stage when
// the stage trained it (the weights themselves are in it<i>_<type>.encoder).
struct StageCheckpoint {
  std::vector<TypeAnnotation> joints;  // n, index = joint
  std::optional<double> alpha;         // encoder's alpha after training
  std::optional<double> encoder_loss;
};
std::string stage_checkpoint_json(const StageCheckpoint& s);
// Each annotation's range and confidence are derived again from its stored values and errors
// with `range` (the current resolve settings), so a resumed run may change those without
// fitting again.
StageCheckpoint parse_stage_checkpoint(std::string_view text, MotionType type, const RangeConfig& range, int32_t n,
                                       const std::string& file);

}  // namespace ukmd::pipeline
