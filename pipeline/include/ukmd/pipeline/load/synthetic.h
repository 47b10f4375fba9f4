// Synthetic part-segmented collections in the PartNet-Mobility on-disk layout, for tests, demos
// and `ukmd-gen`. Four seeded categories of simple geometry (boxes, cylinders, tubes), units ~1,
// +Y up, the floor at y = 0, the front facing +Z:
//   cabinet (StorageFurniture)  body of panels; 1-3 columns, each a hinged door (left or right
//                               hinge, +-Y axis) or a stack of 1-3 sliding drawers (+-Z)
//   laptop  (Laptop)            base + keyboard; lid hinged on the back edge, open at rest
//   box     (Box)               open box body; one lid hinged at the back, or two side flaps
//   bucket  (Bucket)            cylinder wall + bottom; a semicircular handle hinged at the rim
// Sizes, part counts, hinge sides, axis signs, limit orderings and limit forms (noLimit, the
// newer slider form with rotates/rotationLimit, ids naming leaves or internal nodes) vary
// across a collection the way they do in the real data. A SynthShape holds everything written,
// so a test knows the exact ground truth (expected_ground_truth) of what the loader reads back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/mobility.h"

namespace ukmd::pipeline {

enum class SynthCategory : uint8_t { kCabinet, kLaptop, kBox, kBucket };
inline constexpr SynthCategory kAllSynthCategories[] = {SynthCategory::kCabinet, SynthCategory::kLaptop,
                                                        SynthCategory::kBox, SynthCategory::kBucket};
std::string_view to_string(SynthCategory c);  // "cabinet", "laptop", "box", "bucket"
std::string_view model_cat(SynthCategory c);  // "StorageFurniture", "Laptop", "Box", "Bucket"
// From to_string's names (or model_cat's, case-insensitive); throws std::invalid_argument.
SynthCategory synth_category_from_string(std::string_view s);

// One mobility_v2.json entry with its geometry (rest pose, shape frame).
struct SynthEntry {
  std::string name;                                  // entry name, e.g. "door"
  std::string joint;                                 // hinge | slider | heavy | free | static | ...
  std::vector<std::pair<std::string, Mesh>> pieces;  // (leaf name, mesh): one result.json leaf + OBJ each
  Vec3d origin = Vec3d::Zero();                      // jointData.axis.origin (hinge/slider only)
  Vec3d direction = Vec3d::Zero();                   // jointData.axis.direction, unit
  double limit_a = 0.0, limit_b = 0.0;               // jointData.limit a, b: degrees (hinge) / lengths (slider)
  bool no_limit = false;                             // limit.noLimit
  bool new_slider_form = false;                      // also write rotates/noRotationLimit/rotationLimit
  bool ids_name_leaves = true;                       // parts[] name the leaves (else the entry's internal node)
  int32_t parent = -1;                               // entry `parent`
};

struct SynthShape {
  std::string id;  // object folder name (numeric, like the real ids)
  SynthCategory category = SynthCategory::kCabinet;
  std::vector<SynthEntry> entries;  // mobility_v2.json order
};

// The ground truth the loader must produce for `e` before pose variation (OBJ frame).
GroundTruth expected_ground_truth(const SynthEntry& e);

// One shape of category `c`, all randomness from `rng`.
SynthShape make_synthetic_shape(SynthCategory c, const std::string& id, Rng& rng);

// Writes `shape` as the object folder `dir` (meta.json, result.json, mobility_v2.json,
// textured_objs/new-<k>.obj). Atomic: everything goes to a sibling temporary folder first, which
// is then renamed to `dir` (an existing `dir` is replaced). Throws std::runtime_error on I/O error.
void write_synthetic_shape(const SynthShape& shape, const std::filesystem::path& dir);

// `count` shapes of `c` from seed `seed` (shape i from Rng(seed).split(i)), written to
// <out>/<model_cat(c)>/<id>/. Returns the shapes written, in id order.
std::vector<SynthShape> write_synthetic_collection(SynthCategory c, int count, uint64_t seed,
                                                   const std::filesystem::path& out);

// Primitive meshes (outward-facing triangles), shape frame.
Mesh box_mesh(const Vec3f& lo, const Vec3f& hi);  // closed axis-aligned cuboid, 12 triangles
// Side wall of a +Y cylinder from base centre `c` (radius r, height h, `segments` sides), with
// optional bottom and top discs.
Mesh cylinder_mesh(const Vec3f& c, float r, float h, int segments, bool bottom, bool top);
// A closed tube of radius r (`sides`-gon cross-section) along `path` (#path x 3, >= 2 rows).
Mesh tube_mesh(const Points& path, float r, int sides = 6);
// Rotates (about `axis` through `center`, radians, right-handed) / translates a mesh in place.
void rotate_mesh(Mesh& m, const Vec3d& axis, const Vec3d& center, double angle);

}  // namespace ukmd::pipeline
