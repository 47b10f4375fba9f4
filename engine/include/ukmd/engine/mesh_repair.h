// Mesh repair for consumers that need a well-formed surface: simulators (MuJoCo refuses a mesh
// in which two faces run the same edge in the same direction) and mass properties (a signed
// volume needs one orientation per surface). PartNet-Mobility meshes are triangle soups with
// duplicated vertices, degenerate and doubled faces, and inconsistent winding.
//   repair_mesh: welds vertices closer than the tolerance (grid cells, first vertex kept), drops
//     faces with a repeated corner or zero area and faces that repeat another's corners, orients
//     every edge-connected patch consistently (breadth first over edges with two faces), turns
//     each patch outward (non-negative signed volume about its centroid), and guarantees that no
//     directed edge is used twice: a face that still repeats one is flipped, or failing that
//     (an edge shared by three or more faces) given its own copies of its corners.
//   face_components: faces grouped by shared vertices (after repair_mesh: the mesh's pieces).
#pragma once

#include <cstdint>

#include "ukmd/engine/components.h"
#include "ukmd/engine/mesh.h"

namespace ukmd {

struct RepairStats {
  int32_t welded = 0;      // vertices merged into an earlier one
  int32_t degenerate = 0;  // faces dropped: a repeated corner or zero area
  int32_t duplicate = 0;   // faces dropped: the same corners as an earlier face
  int32_t flipped = 0;     // faces whose winding was reversed
  int32_t split = 0;       // faces given their own corner copies (non-manifold edges)
};

// `mesh` any triangle mesh (indices checked). weld_tol < 0 selects 1e-6 x the bounding-box
// diagonal. The result references only used vertices, in order of first use; faces keep their
// input order. `stats` (optional) receives the counts.
Mesh repair_mesh(const Mesh& mesh, double weld_tol = -1, RepairStats* stats = nullptr);

// Labels #F faces: faces sharing a vertex index are in one component. Deterministic: component
// k is the one whose first face is the k-th to appear.
Components face_components(const Mesh& mesh);

}  // namespace ukmd
