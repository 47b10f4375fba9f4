#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <utility>

#include <Eigen/Geometry>

#include "ukmd/engine/box.h"
#include "ukmd/engine/mass.h"
#include "ukmd/engine/mesh_repair.h"

using ukmd::Mesh;

namespace {

// The 12 outward triangles of the box [0,a] x [0,b] x [0,c] over 8 shared corners.
Mesh box_mesh(double a, double b, double c, Eigen::Vector3d o = Eigen::Vector3d::Zero()) {
  Mesh m;
  m.V.resize(8, 3);
  for (int k = 0; k < 8; ++k)
    m.V.row(k) = (o + Eigen::Vector3d((k & 1) ? a : 0, (k & 2) ? b : 0, (k & 4) ? c : 0)).cast<float>().transpose();
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

// The brute-force twin of the guarantee: no directed edge twice, no repeated corner.
bool directed_edges_unique(const Mesh& m) {
  std::set<std::pair<int, int>> seen;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    if (m.F(f, 0) == m.F(f, 1) || m.F(f, 1) == m.F(f, 2) || m.F(f, 0) == m.F(f, 2)) return false;
    for (int k = 0; k < 3; ++k)
      if (!seen.insert({m.F(f, k), m.F(f, (k + 1) % 3)}).second) return false;
  }
  return true;
}

// A soup: every triangle its own three vertices, about half of them reversed, in shuffled order.
Mesh soup(const Mesh& m, std::mt19937& rng) {
  Mesh s;
  s.V.resize(3 * m.F.rows(), 3);
  s.F.resize(m.F.rows(), 3);
  std::vector<Eigen::Index> order(static_cast<size_t>(m.F.rows()));
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<Eigen::Index>(i);
  std::shuffle(order.begin(), order.end(), rng);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Index g = order[static_cast<size_t>(f)];
    const bool rev = rng() & 1;
    for (int k = 0; k < 3; ++k) {
      s.V.row(3 * f + k) = m.V.row(m.F(g, rev ? (3 - k) % 3 : k));
      s.F(f, k) = static_cast<int32_t>(3 * f + k);
    }
  }
  return s;
}

}  // namespace

TEST_CASE("repair_mesh: a shuffled, half-reversed triangle soup of a box becomes the closed outward box") {
  std::mt19937 rng(7);
  const Mesh box = box_mesh(2, 1, 0.5, {3, -1, 2});
  for (int trial = 0; trial < 20; ++trial) {
    ukmd::RepairStats st;
    const Mesh r = ukmd::repair_mesh(soup(box, rng), -1, &st);
    CHECK(r.V.rows() == 8);
    CHECK(r.F.rows() == 12);
    CHECK(st.welded == 36 - 8);
    CHECK(st.split == 0);
    CHECK(directed_edges_unique(r));
    const ukmd::MassProperties mp = ukmd::solid_mass(r, 1.0);
    CHECK(mp.mass == doctest::Approx(1.0).epsilon(1e-6));  // outward: +volume
  }
}

TEST_CASE("repair_mesh drops degenerate and doubled faces and separates an edge shared by three faces") {
  Mesh m = box_mesh(1, 1, 1);
  Mesh extra;
  extra.V = m.V;
  extra.F.resize(16, 3);
  extra.F.topRows(12) = m.F;
  extra.F.row(12) << 0, 2, 1;  // the same face again
  extra.F.row(13) << 2, 0, 1;  // the same corners, the other way round
  extra.F.row(14) << 3, 3, 5;  // a repeated corner
  extra.F.row(15) << 0, 3, 2;  // a fin on the edge 0-2: three faces now share it
  ukmd::RepairStats st;
  const Mesh r = ukmd::repair_mesh(extra, -1, &st);
  CHECK(st.duplicate == 2);
  CHECK(st.degenerate == 1);
  CHECK(r.F.rows() == 13);
  CHECK(directed_edges_unique(r));
  // zero-area (collinear) faces go too
  Mesh line;
  line.V.resize(3, 3);
  line.V << 0, 0, 0, 1, 0, 0, 2, 0, 0;
  line.F.resize(1, 3);
  line.F << 0, 1, 2;
  CHECK(ukmd::repair_mesh(line).F.rows() == 0);
  CHECK(ukmd::repair_mesh(Mesh{}).F.rows() == 0);
}

TEST_CASE("repair_mesh: random triangle soups always come out with unique directed edges") {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> vi(0, 11);
  for (int trial = 0; trial < 200; ++trial) {
    Mesh m;
    m.V.resize(12, 3);
    for (int i = 0; i < 12; ++i) m.V.row(i) = Eigen::Vector3f(float(rng() % 3), float(rng() % 3), float(rng() % 3));
    m.F.resize(30, 3);
    for (int f = 0; f < 30; ++f) m.F.row(f) << vi(rng), vi(rng), vi(rng);
    ukmd::RepairStats st;
    const Mesh r = ukmd::repair_mesh(m, -1, &st);
    CHECK(directed_edges_unique(r));
    CHECK(r.F.rows() + st.degenerate + st.duplicate == 30);
  }
}

TEST_CASE("face_components: two boxes are two components, labels in order of first face") {
  const Mesh a = box_mesh(1, 1, 1), b = box_mesh(1, 1, 1, {5, 0, 0});
  const Mesh ab[] = {b, a};
  const Mesh m = ukmd::merge_meshes(std::span<const Mesh>(ab));
  const ukmd::Components c = ukmd::face_components(m);
  CHECK(c.count == 2);
  CHECK(c.label.front() == 0);
  CHECK(c.label.back() == 1);
  CHECK(std::count(c.label.begin(), c.label.end(), 0) == 12);
}

TEST_CASE("solid_mass: a box mesh against the closed form, moved and rotated, combine of two halves") {
  const Mesh m = box_mesh(2, 1, 0.5, {10, 20, -5});
  const ukmd::MassProperties p = ukmd::solid_mass(m, 3.0);
  const double mass = 3.0 * 2 * 1 * 0.5;
  CHECK(p.mass == doctest::Approx(mass));
  CHECK((p.centre - Eigen::Vector3d(11, 20.5, -4.75)).norm() < 1e-6);
  const Eigen::Vector3d diag(mass * (1 + 0.25) / 12, mass * (0.25 + 4) / 12, mass * (4 + 1) / 12);
  CHECK((p.inertia - Eigen::Matrix3d(diag.asDiagonal())).norm() < 1e-6);
  ukmd::Box b;
  b.c = Eigen::Vector3f(11, 20.5, -4.75);
  b.z = Eigen::Vector3f(1, 0.5, 0.25);
  const ukmd::MassProperties q = ukmd::box_mass(b, 3.0);
  CHECK(q.mass == doctest::Approx(mass));
  CHECK((q.inertia - p.inertia).norm() < 1e-6);
  // a rotated box: the inertia rotates as R I R^T
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Mesh rm = m;
  for (Eigen::Index i = 0; i < rm.V.rows(); ++i)
    rm.V.row(i) = (R * rm.V.row(i).cast<double>().transpose()).cast<float>().transpose();
  const ukmd::MassProperties pr = ukmd::solid_mass(rm, 3.0);
  CHECK(pr.mass == doctest::Approx(mass).epsilon(1e-5));
  CHECK((pr.inertia - R * p.inertia * R.transpose()).norm() < 1e-4);
  // two halves along x combine to the whole
  const ukmd::MassProperties halves[] = {ukmd::solid_mass(box_mesh(1, 1, 0.5, {10, 20, -5}), 3.0),
                                         ukmd::solid_mass(box_mesh(1, 1, 0.5, {11, 20, -5}), 3.0)};
  const ukmd::MassProperties whole = ukmd::combine(halves);
  CHECK(whole.mass == doctest::Approx(mass));
  CHECK((whole.centre - p.centre).norm() < 1e-6);
  CHECK((whole.inertia - p.inertia).norm() < 1e-5);
  CHECK(ukmd::combine({}).mass == 0.0);
}
