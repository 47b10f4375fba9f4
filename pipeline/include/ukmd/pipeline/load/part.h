// Part: one articulated part of a loaded shape (a mobility_v2.json entry whose meshes are merged),
// after pose variation and filtering. Its geometry and ground truth are in the shape frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/pipeline/load/mobility.h"

namespace ukmd::pipeline {

struct Part {
  int32_t id = -1;                // index among the shape's kept parts (0..n-1, §1.6 renumbering)
  int32_t mobility_index = -1;    // entry index in mobility_v2.json
  int32_t mobility_id = -1;       // entry `id`
  std::string name;               // entry `name`
  std::string joint;              // entry `joint` as written (hinge, slider, heavy, ...)
  std::vector<std::string> objs;  // mesh names merged into `mesh`
  Mesh mesh;                      // merged mesh, shape frame (posed); empty if !keep_meshes
  double area = 0.0;              // mesh surface area (pose does not change it)
  Aabb aabb;                      // of the posed mesh
  bool is_root = false;           // §1.4 ground contact
  double footprint = 0.0;         // §1.4 x-z hull area of its samples in the ground band
  std::vector<int32_t> carried;   // parts (ids in this shape) moved with it by pose variation;
                                  // carried parts that were filtered out are not listed
  GroundTruth gt;                 // shape frame; gt.pose_offset is the sampled s
};

}  // namespace ukmd::pipeline
