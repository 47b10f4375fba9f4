// Why a shape or a part did not make it into a Dataset. Every skip the loader makes (bad input
// files, the filters and shape-level drops of METHOD.md §1.3, §1.6, §1.7, §2 and G23) is
// recorded as a Drop carrying one DropReason. The reason strings are stable identifiers: tools
// print them, JSON reports carry them, and scripts may count them, so never rename one.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

enum class DropReason : uint8_t {
  // Bad input (the shape is skipped, the rest loads).
  kMissingFile,       // "missing_file": meta.json / result.json / mobility_v2.json / an OBJ absent
  kMalformedFile,     // "malformed_file": unparsable JSON or a field of the wrong type/shape
  kBadMesh,           // "bad_mesh": OBJ parse error, non-finite vertex, part without geometry
  kUnknownJointType,  // "unknown_joint_type": a `joint` string outside the known set
  kCategoryMismatch,  // "category_mismatch": meta.json model_cat differs from the requested one
  // Shape-level drops of the method (G23).
  kRangeExcludesRest,  // "range_excludes_rest": a GT range lies entirely on one side of 0 (§1.3)
  kTooFewParts,        // "too_few_parts": <= 1 part left after filtering (§1.6)
  kGraphNoEdges,       // "graph_no_edges": the geometric part graph has no edge (§1.7)
  kGraphIsolatedPart,  // "graph_isolated_part": some part has no neighbour (§1.7)
  kBaseInMovingGroup,  // "base_in_moving_group": the chosen base part moves with p (§2 step 4)
  kNoBasePoints,       // "no_base_points": no pool point inside the base part's box (§2 step 4)
  kInternalError,      // "internal_error": an unexpected exception while processing the shape
  // Part-level drops (§1.6): the part is removed, the shape may survive.
  kPartNonFinite,       // "part_non_finite": NaN/Inf in the part's samples
  kPartMultiComponent,  // "part_multi_component": >= 2 point components
  kPartTooSmall,        // "part_too_small": max OBB half-extent / shape's < small_part_ratio
};

inline constexpr int kNumDropReasons = 15;

std::string_view to_string(DropReason r);
// Inverse of to_string; throws std::invalid_argument for an unknown string.
DropReason drop_reason_from_string(std::string_view s);
// True for the three §1.6 part filters (the shape itself survives them).
inline bool is_part_drop(DropReason r) { return r >= DropReason::kPartNonFinite; }

// One recorded skip.
struct Drop {
  std::string shape_id;  // folder name of the shape
  int32_t part = -1;     // mobility_v2.json entry index for part drops, else -1
  DropReason reason = DropReason::kInternalError;
  std::string detail;  // human-readable; names the file (and line) for bad input
};

// Thrown inside the loader to skip a shape with a reason; caught per shape and turned into a
// Drop, never escapes load_dataset. Derives from InputError so a caller of the lower-level
// parsers (mobility.h) may catch it as bad input.
struct ShapeSkipped : InputError {
  ShapeSkipped(DropReason r, const std::string& what) : InputError(what), reason(r) {}
  DropReason reason;
};

}  // namespace ukmd::pipeline
