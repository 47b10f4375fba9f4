// Joint: the unit every later stage works on (METHOD.md §2). One joint per kept part p of a
// shape: the geometry that moves with p (moving group -> cloud M and its oriented box), the
// geometry it moves against (base cloud B from p's largest neighbours, inside the largest
// neighbour's Y-aligned box, and B's Y-aligned box), point-component counts, contact points,
// and p's ground truth. All clouds, boxes and GT are in the shape frame (posed, +Y up).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ukmd/engine/rng.h"
#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/drop_reason.h"
#include "ukmd/pipeline/load/load_config.h"
#include "ukmd/pipeline/load/part.h"
#include "ukmd/pipeline/load/part_graph.h"

namespace ukmd::pipeline {

struct Joint {
  std::string shape_id;                    // folder name of the shape
  int32_t shape_index = -1;                // index in Dataset::shapes
  int32_t part_id = -1;                    // the part p this joint is built for (Part::id)
  int32_t index = -1;                      // global joint index: position in Dataset::joints
  std::vector<int32_t> mov_part_indices;   // moving group, [0] == part_id, then carried parts
  std::vector<int32_t> base_part_indices;  // {nb*}: p's neighbour with the largest mesh area
  std::vector<int32_t> base_pool_parts;    // top base_neighbours neighbours by area (desc)
  Points mov_pc;                           // #P x 3 (P = part_points): samples of the moving group
  Points base_pc;                          // #P x 3: pool samples inside nb*'s box, resampled
  Box mov_box;                             // min_volume_box(mov_pc): z ascending, det R = +1
  Box base_box;                            // y_aligned_box(base_pc): R = [long, +Y, short]
  int32_t mov_comp_count = 0;              // §2.5 comps(M)
  int32_t base_comp_count = 0;             // §2.5 comps(B)
  // §2.6 contact multisets: K = int(P * contact_fraction) rows of mov_pc and base_pc (pair k is
  // (contact_mov[k], contact_base[k])), the first K pairs in moving-major order closer than
  // contact_threshold, the smallest multiple of contact_step giving >= K pairs. Duplicates kept.
  std::vector<int32_t> contact_mov, contact_base;
  double contact_threshold = 0.0;
  GroundTruth gt;  // of part p, shape frame
};

// §2.6 on clouds M (#M x 3) and B (#B x 3): fills mov/base with K index pairs, returns the
// threshold. K > #M #B is clamped to #M #B.
double contact_indices(const Points& M, const Points& B, int K, double step, std::vector<int32_t>& mov,
                       std::vector<int32_t>& base);

// §2 for every part of one shape, in part order. `parts` are the kept parts (shape frame, meshes
// present), `graph` their §1.7 graph. Joint k samples from rng.split(k). Throws ShapeSkipped with
// kBaseInMovingGroup or kNoBasePoints (the whole shape is dropped, as the reference does).
// shape_id/shape_index/index are left for the caller to fill.
std::vector<Joint> build_joints(const std::vector<Part>& parts, const PartGraph& graph, const LoadConfig& cfg,
                                const Rng& rng);

}  // namespace ukmd::pipeline
