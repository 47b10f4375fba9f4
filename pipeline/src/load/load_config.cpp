#include "ukmd/pipeline/load/load_config.h"

#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

void LoadConfig::validate() const {
  UKMD_CHECK(pose_level >= 0 && pose_level <= 5, "[pipeline] pose_level must be in 0..5, got " << pose_level);
  UKMD_CHECK(part_points > 0, "[pipeline] part_points must be > 0, got " << part_points);
  UKMD_CHECK(
      root_samples > 0 && filter_samples > 0 && graph_samples > 0 && base_pool_samples > 0 && pre_graph_samples > 0,
      "[pipeline] sample counts must be > 0");
  UKMD_CHECK(base_neighbours >= 1, "[pipeline] base_neighbours must be >= 1, got " << base_neighbours);
  UKMD_CHECK(contact_step > 0.0, "[pipeline] contact_step must be > 0, got " << contact_step);
  UKMD_CHECK(contact_fraction >= 0.0 && contact_fraction <= 1.0,
             "[pipeline] contact_fraction must be in [0, 1], got " << contact_fraction);
  UKMD_CHECK(root_band >= 0.0 && root_band <= 1.0, "[pipeline] root_band must be in [0, 1]");
  UKMD_CHECK(small_part_ratio >= 0.0, "[pipeline] small_part_ratio must be >= 0");
  UKMD_CHECK(graph_threshold > 0.0 && pre_graph_threshold > 0.0, "[pipeline] graph thresholds must be > 0");
}

}  // namespace ukmd::pipeline
