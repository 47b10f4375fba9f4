// Pose variation and root labelling (METHOD.md §1.4, §1.5, G3, G4, G5).
// Root: a part whose lowest sample lies in the bottom band of the shape height; its footprint is
// the area of the ground-plane (x-z) hull of its samples in that band. Pose variation:
// each movable part p, in index order, is moved by an offset s ~ U[0.2 L min, 0.2 L max] along
// its own GT joint, together with the parts it carries (if p is a non-root cut vertex of the pre
// graph: the root-free components hanging off it); the GT axes/centres of carried parts move
// with them. Meshes and GT are changed in place, in the shape frame. Rotations follow the
// right-hand rule about the unit axis (Rodrigues), x -> R (x - c) + c.
#pragma once

#include <cstdint>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/mobility.h"
#include "ukmd/pipeline/load/part_graph.h"

namespace ukmd::pipeline {

// Rodrigues rotation by `angle` (radians) about unit-normalised `axis`.
Mat3d rotation_about(const Vec3d& axis, double angle);

// In place: rows of `X` (#X x 3) -> R(axis, angle) (x - center) + center, in double.
void rotate_points(Points& X, const Vec3d& axis, const Vec3d& center, double angle);
void translate_points(Points& X, const Vec3d& offset);

// §1.4 per part (index = part): root when its lowest of `samples` surface samples is below
// h_min + band (h_max - h_min) over all parts' samples; footprint the area of the x-z convex
// hull of its samples below that height (0 for a non-root, and for a root that meets the band
// only along a line). Part k samples from rng.split(k).
struct GroundContact {
  std::vector<bool> root;
  std::vector<double> footprint;
};
GroundContact label_roots(const std::vector<const Mesh*>& meshes, int samples, double band, const Rng& rng);

// §1.5 on `meshes` and `gt` (n each, shape frame), in place. `is_root`, `pre` are the labels and
// the pre graph of the unposed shape. Part p's offset is drawn from rng.split(p) and stored in
// gt[p].pose_offset (0 for static parts and level 0). fix_child_centre (G5) moves a slider-carried
// part's own centre (the reference writes the pivot's translated centre there). Returns, per
// part, the parts it carried (empty when none).
std::vector<std::vector<int32_t>> vary_pose(std::vector<Mesh>& meshes, std::vector<GroundTruth>& gt,
                                            const std::vector<bool>& is_root, const PartGraph& pre, int level,
                                            bool fix_child_centre, const Rng& rng);

// G3: rotates every mesh and GT (axis and centre) by phi ~ U(0, 2pi) about the world Y axis
// through the origin; returns phi.
double apply_up_rotation(std::vector<Mesh>& meshes, std::vector<GroundTruth>& gt, Rng& rng);

}  // namespace ukmd::pipeline
