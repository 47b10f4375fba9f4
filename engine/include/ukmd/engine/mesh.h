// Mesh: an indexed triangle mesh (vertex positions V, triangles F) plus its OBJ input/output.
// PartNet-Mobility parts arrive as OBJ files; every other geometric quantity of a part (samples,
// boxes, BVHs, areas) is derived from this type. Polygons are fan-triangulated on read, so a
// Mesh only ever holds triangles. Degenerate (zero-area) triangles are kept as they are: they
// contribute nothing to areas or samples, and a BVH handles them.
// Errors in OBJ files throw ukmd::InputError "<file>:<line>: <what>"; API misuse (an index out
// of range in a Mesh built in code) throws std::invalid_argument via UKMD_CHECK.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>

#include <Eigen/Core>

#include "ukmd/engine/types.h"

namespace ukmd {

using Faces = Eigen::Matrix<int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct Mesh {
  Points V;  // #V x 3 vertex positions, world frame
  Faces F;   // #F x 3 zero-based vertex indices, counter-clockwise seen from outside
};

// Axis-aligned bounding box; lo > hi componentwise (empty) only for an empty input.
struct Aabb {
  Vec3f lo;
  Vec3f hi;
};

// Reads a Wavefront OBJ file. Understands `v x y z [w|r g b]`, `f` with `v`, `v/vt`, `v//vn`
// and `v/vt/vn` corners, positive (1-based, possibly forward) and negative (relative)
// indices, polygons (fan-triangulated around the first corner), `#` comments and CRLF line
// ends. `vt`, `vn`, `vp`, `l`, `p`, `g`, `o`, `s`, `usemtl`, `mtllib` and unknown keywords are
// ignored. Throws InputError (file and line named) for a missing/unreadable file, a malformed
// number, a non-finite coordinate, a face with < 3 corners, or an index of 0 / out of range.
Mesh read_obj(const std::filesystem::path& path);

// As read_obj, from OBJ text already in memory; `name` is the file name used in messages.
Mesh parse_obj(std::string_view text, std::string_view name = "<memory>");

// `mesh` as OBJ text: `v` lines with round-trip float precision, then 1-based `f` lines.
std::string obj_text(const Mesh& mesh);

// Writes obj_text(mesh) to `path` (a plain write; engine/file.h for a durable one). Throws
// std::runtime_error naming the file when it cannot be written.
void write_obj(const std::filesystem::path& path, const Mesh& mesh);

// Concatenates meshes (vertex blocks stacked in order, face indices offset accordingly).
Mesh merge_meshes(std::span<const Mesh> meshes);
Mesh merge_meshes(std::span<const Mesh* const> meshes);  // same, without copying inputs first

// Throws std::invalid_argument unless every index of F lies in [0, #V) (`who` prefixes the
// message, e.g. "[bvh]"). Called by every consumer of a Mesh built outside read_obj.
void check_mesh(const Mesh& mesh, std::string_view who);

// #F triangle areas (double, so sums over large meshes stay accurate); 0 for degenerate ones.
Eigen::VectorXd face_areas(const Mesh& mesh);
// Total surface area: the sum of face_areas in face order.
double surface_area(const Mesh& mesh);

// Bounding box of the rows of `X` (#X x 3); of mesh.V for a mesh (unreferenced vertices
// included). Empty input gives lo = +inf, hi = -inf.
Aabb bounding_box(const Points& X);
inline Aabb bounding_box(const Mesh& mesh) { return bounding_box(mesh.V); }

}  // namespace ukmd
