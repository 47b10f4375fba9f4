// Geometry shared by the export and simulator tests: boxes and a cabinet shell with a drawer.
#pragma once

#include "ukmd/engine/box.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/pipeline/output/urdf.h"

namespace ukmd::pipeline::testing {

// The 12 outward triangles of the axis-aligned box [lo, hi] over its 8 corners.
inline Mesh box_mesh(const Vec3d& lo, const Vec3d& hi) {
  return ukmd::box_mesh(ukmd::aabb_as_box(lo.cast<float>(), hi.cast<float>()));
}

// A cabinet shell open at +z, one connected mesh (the box's faces without the two front
// triangles), and a drawer inside it sliding out along +z by 0.8.
inline Kinematics shell_and_drawer() {
  const Mesh shell = box_mesh({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5});
  Mesh open;
  open.V = shell.V;
  open.F.resize(10, 3);
  int r = 0;
  for (int f = 0; f < 12; ++f)
    if (f != 2 && f != 3) open.F.row(r++) = shell.F.row(f);  // faces 2, 3 are the z = +0.5 side
  Kinematics k;
  k.name = "cabinet";
  k.links = {{"shell", open}, {"drawer", box_mesh({-0.4, -0.4, -0.4}, {0.4, 0.4, 0.45})}};
  k.joints = {{"slide", KinJointType::kPrismatic, 0, 1, Vec3d::UnitZ(), Vec3d::Zero(), 0.0, 0.8}};
  return k;
}

}  // namespace ukmd::pipeline::testing
