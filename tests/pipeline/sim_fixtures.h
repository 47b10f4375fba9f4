// Geometry shared by the export and simulator tests: boxes and a cabinet shell with a drawer.
#pragma once

#include "ukmd/engine/mesh.h"
#include "ukmd/pipeline/urdf.h"

namespace ukmd::pipeline::testing {

// The 12 outward triangles of the axis-aligned box [lo, hi] over its 8 corners.
inline Mesh box_mesh(const Vec3d& lo, const Vec3d& hi) {
  Mesh m;
  m.V.resize(8, 3);
  for (int k = 0; k < 8; ++k)
    m.V.row(k) << float((k & 1) ? hi.x() : lo.x()), float((k & 2) ? hi.y() : lo.y()), float((k & 4) ? hi.z() : lo.z());
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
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
