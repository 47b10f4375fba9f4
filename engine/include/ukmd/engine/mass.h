// Mass properties of rigid solids: mass, centre of mass and inertia tensor, what a simulator
// needs for every body. A solid is a closed, outward-oriented triangle mesh (a convex hull, a
// repaired watertight piece) or an oriented box; a body made of several solids sums them with
// the parallel-axis theorem.
//   solid_mass  the divergence theorem over the faces (the polyhedral mass integrals of
//               Eberly, "Polyhedral Mass Properties", 2002), vertices taken relative to their
//               mean for accuracy far from the origin. An open or inward mesh gives a wrong
//               (possibly negative) volume: callers pass closed outward solids only.
//   box_mass    the closed form m (b^2 + c^2) / 12 in the box frame, rotated to world axes.
//   combine     total mass, mass-weighted centre, inertias shifted to it and summed.
#pragma once

#include <span>

#include <Eigen/Core>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"

namespace ukmd {

struct MassProperties {
  double mass = 0.0;
  Vec3d centre = Vec3d::Zero();                       // centre of mass, mesh frame
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  // about `centre`, mesh-frame axes, symmetric
};

// `solid` closed, outward (counter-clockwise seen from outside) triangles; density > 0.
// Mass = density x enclosed volume (negative when the mesh is inward).
MassProperties solid_mass(const Mesh& solid, double density);

// The solid box (R, c, z half-extents) at `density`.
MassProperties box_mass(const Box& box, double density);

// Sum of bodies rigidly joined; an empty or massless set gives all zeros.
MassProperties combine(std::span<const MassProperties> parts);

}  // namespace ukmd
