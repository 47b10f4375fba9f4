#include "ukmd/pipeline/load/drop_reason.h"

#include <array>
#include <stdexcept>

namespace ukmd::pipeline {
namespace {
constexpr std::array<std::string_view, kNumDropReasons> kNames = {
    "missing_file",        "malformed_file", "bad_mesh",        "unknown_joint_type",   "category_mismatch",
    "range_excludes_rest", "too_few_parts",  "graph_no_edges",  "graph_isolated_part",  "base_in_moving_group",
    "no_base_points",      "internal_error", "part_non_finite", "part_multi_component", "part_too_small"};
static_assert(static_cast<int>(DropReason::kPartTooSmall) + 1 == kNumDropReasons, "kNames must list every DropReason");
}  // namespace

std::string_view to_string(DropReason r) { return kNames.at(static_cast<size_t>(r)); }

DropReason drop_reason_from_string(std::string_view s) {
  for (size_t i = 0; i < kNames.size(); ++i)
    if (kNames[i] == s) return static_cast<DropReason>(i);
  throw std::invalid_argument("[pipeline] unknown drop reason '" + std::string(s) + "'");
}

}  // namespace ukmd::pipeline
