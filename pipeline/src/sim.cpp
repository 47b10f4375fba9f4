#include "ukmd/pipeline/sim.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <numbers>
#include <stdexcept>
#include <system_error>

#include "ukmd/engine/box.h"
#include "ukmd/engine/file.h"
#include "ukmd/engine/convex_hull.h"
#include "ukmd/engine/mesh_repair.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/sampling.h"

namespace ukmd::pipeline {
namespace {

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("[sim] " + what); }

// A convex piece: the faces of the visual mesh it covers, its solid, and the solid's planes.
struct Piece {
  std::vector<int32_t> faces;
  Mesh solid;
  Eigen::Matrix<double, Eigen::Dynamic, 4> planes;  // n.x n.y n.z d per face: inside when n.x < d
  Aabb box{Vec3f::Zero(), Vec3f::Zero()};
  int depth = 0;
};

// The 12 outward triangles of `b`.
Mesh box_solid(const Box& b) {
  Mesh m;
  m.V = box_corners(b);
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  if (b.R.determinant() < 0) m.F.col(1).swap(m.F.col(2));
  return m;
}

// The solid of the vertices of `faces`: their hull, or their box grown to `thick` when flat/thin.
Mesh piece_solid(const Mesh& visual, const std::vector<int32_t>& faces, double thick) {
  std::vector<int32_t> id(static_cast<size_t>(visual.V.rows()), -1);
  std::vector<int32_t> verts;
  for (int32_t f : faces)
    for (int k = 0; k < 3; ++k) {
      const int32_t v = visual.F(f, k);
      if (id[static_cast<size_t>(v)] < 0) {
        id[static_cast<size_t>(v)] = static_cast<int32_t>(verts.size());
        verts.push_back(v);
      }
    }
  Points P(static_cast<Eigen::Index>(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = visual.V.row(verts[i]);
  Box b = min_volume_box(P);
  const Hull3 h = 2.0 * b.z.minCoeff() < thick ? Hull3{} : convex_hull_3d(P.cast<double>());
  if (h.empty()) {
    if (!b.R.allFinite() || !b.c.allFinite() || !b.z.allFinite() || std::abs(b.R.determinant() - 1.0f) > 1e-3f) {
      const Aabb a = bounding_box(P);  // the box fit failed (a degenerate frame): the points' box
      b.R.setIdentity();
      b.c = 0.5f * (a.lo + a.hi);
      b.z = 0.5f * (a.hi - a.lo);
    }
    b.z = b.z.cwiseMax(static_cast<float>(0.5 * thick));
    return box_solid(b);
  }
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(h.vertices.size()), 3);
  std::vector<int32_t> slot(verts.size(), -1);
  for (size_t i = 0; i < h.vertices.size(); ++i) {
    slot[static_cast<size_t>(h.vertices[i])] = static_cast<int32_t>(i);
    m.V.row(static_cast<Eigen::Index>(i)) = P.row(h.vertices[i]);
  }
  m.F.resize(static_cast<Eigen::Index>(h.faces.size()), 3);
  for (size_t f = 0; f < h.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) m.F(static_cast<Eigen::Index>(f), k) = slot[static_cast<size_t>(h.faces[f](k))];
  return m;
}

void finish_piece(Piece& p, const Mesh& visual, double thick) {
  p.solid = piece_solid(visual, p.faces, thick);
  p.box = bounding_box(p.solid);
  p.planes.resize(p.solid.F.rows(), 4);
  for (Eigen::Index f = 0; f < p.solid.F.rows(); ++f) {
    const Vec3d a = p.solid.V.row(p.solid.F(f, 0)).cast<double>().transpose();
    const Vec3d b = p.solid.V.row(p.solid.F(f, 1)).cast<double>().transpose();
    const Vec3d c = p.solid.V.row(p.solid.F(f, 2)).cast<double>().transpose();
    Vec3d n = (b - a).cross(c - a);
    n /= std::max(n.norm(), 1e-300);
    p.planes.row(f) << n.transpose(), n.dot(a);
  }
}

// Points of `X` (#X x 3, the piece's frame) deeper than `tol` inside `p`, up to `limit`.
int64_t count_entered(const Piece& p, const PointsD& X, double tol, int64_t limit) {
  int64_t n = 0;
  const Eigen::RowVector3d lo = p.box.lo.cast<double>().transpose().array() + tol;
  const Eigen::RowVector3d hi = p.box.hi.cast<double>().transpose().array() - tol;
  for (Eigen::Index i = 0; i < X.rows() && n < limit; ++i) {
    const Eigen::RowVector3d x = X.row(i);
    if ((x.array() < lo.array()).any() || (x.array() > hi.array()).any()) continue;
    double worst = -INFINITY;  // signed distance to the hull's planes, < -tol means deep inside
    for (Eigen::Index f = 0; f < p.planes.rows() && worst < -tol; ++f)
      worst = std::max(worst, p.planes.row(f).head<3>().dot(x) - p.planes(f, 3));
    n += worst < -tol;
  }
  return n;
}

int64_t count_entered(const Piece& p, const std::vector<PointsD>& others, double tol, int64_t limit) {
  int64_t n = 0;
  for (size_t i = 0; i < others.size() && n < limit; ++i) n += count_entered(p, others[i], tol, limit - n);
  return n;
}

// The faces of `p` split at the median face centroid along `axis`; false if a side is empty.
bool split_along(const Piece& p, const Mesh& visual, int axis, Piece& a, Piece& b) {
  std::vector<double> t(p.faces.size());
  for (size_t i = 0; i < p.faces.size(); ++i) {
    t[i] = 0.0;
    for (int k = 0; k < 3; ++k) t[i] += visual.V(visual.F(p.faces[i], k), axis) / 3.0;
  }
  std::vector<double> sorted = t;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double median = sorted[sorted.size() / 2];
  a = Piece{};
  b = Piece{};
  for (size_t i = 0; i < t.size(); ++i) (t[i] < median ? a : b).faces.push_back(p.faces[i]);
  a.depth = b.depth = p.depth + 1;
  return !a.faces.empty() && !b.faces.empty();
}

// The split of `p` (along x, y or z) whose two hulls hold the fewest intruding points; false
// when no axis splits it.
bool best_split(const Piece& p, const Mesh& visual, const std::vector<PointsD>& others, double thick, double tol,
                Piece& a, Piece& b) {
  int64_t best = -1;
  for (int axis = 0; axis < 3; ++axis) {
    Piece x, y;
    if (!split_along(p, visual, axis, x, y)) continue;
    finish_piece(x, visual, thick);
    finish_piece(y, visual, thick);
    const int64_t limit = best < 0 ? INT64_MAX : best;
    const int64_t n = count_entered(x, others, tol, limit) + count_entered(y, others, tol, limit);
    if (best < 0 || n < best) {
      best = n;
      a = std::move(x);
      b = std::move(y);
    }
  }
  return best >= 0;
}

// The box of every link's mesh; lo > hi when there is no geometry.
Aabb shape_box(const Kinematics& k) {
  Aabb box{Vec3f::Constant(INFINITY), Vec3f::Constant(-INFINITY)};
  for (const KinLink& l : k.links)
    if (l.mesh.V.rows() > 0) {
      const Aabb b = bounding_box(l.mesh);
      box.lo = box.lo.cwiseMin(b.lo);
      box.hi = box.hi.cwiseMax(b.hi);
    }
  return box;
}

double shape_diagonal(const Kinematics& k) {
  const Aabb b = shape_box(k);
  return b.lo.allFinite() ? (b.hi - b.lo).cast<double>().norm() : 1.0;
}

// Every other link's samples in link `a`'s frame, at rest and across each joint's range.
std::vector<PointsD> intruders(const Kinematics& k, size_t a, const std::vector<PointsD>& samples, int steps) {
  std::vector<PointsD> out;
  std::vector<double> q(k.joints.size(), 0.0);
  auto add_pose = [&](bool rest) {
    const std::vector<Eigen::Isometry3d> T = link_poses(k, q);
    for (size_t b = 0; b < k.links.size(); ++b) {
      if (b == a || samples[b].rows() == 0) continue;
      const Eigen::Isometry3d rel = T[a].inverse() * T[b];
      if (!rest && rel.isApprox(Eigen::Isometry3d::Identity(), 1e-12)) continue;  // no relative motion
      out.push_back((samples[b] * rel.linear().transpose()).rowwise() + rel.translation().transpose());
    }
  };
  add_pose(true);
  for (size_t j = 0; j < k.joints.size(); ++j) {
    const auto [lo, hi] = joint_sweep(k.joints[j]);
    if (!(hi > lo)) continue;
    for (int s = 0; s <= steps; ++s) {
      q[j] = lo + (hi - lo) * s / steps;
      add_pose(false);
    }
    q[j] = 0.0;
  }
  return out;
}

std::vector<Mesh> collision_pieces(const Mesh& visual, const std::vector<PointsD>& others, const SimOptions& opt,
                                   double diag) {
  const double thick = opt.min_thickness * diag, tol = opt.cavity_tolerance * diag;
  const Components comp = face_components(visual);
  std::vector<Piece> todo(static_cast<size_t>(comp.count));
  for (size_t f = 0; f < comp.label.size(); ++f) todo[static_cast<size_t>(comp.label[f])].faces.push_back(static_cast<int32_t>(f));
  for (Piece& p : todo) finish_piece(p, visual, thick);
  std::deque<Piece> queue(std::make_move_iterator(todo.begin()), std::make_move_iterator(todo.end()));
  std::vector<Piece> done;
  int splits = 0;
  while (!queue.empty()) {
    Piece p = std::move(queue.front());
    queue.pop_front();
    const bool room = p.depth < opt.max_split_depth && p.faces.size() >= 2 && splits < opt.max_splits;
    Piece a, b;
    if (room && count_entered(p, others, tol, 1) > 0 && best_split(p, visual, others, thick, tol, a, b)) {
      ++splits;
      queue.push_back(std::move(a));
      queue.push_back(std::move(b));
    } else {
      done.push_back(std::move(p));
    }
  }
  std::vector<Mesh> out;
  for (Piece& p : done) out.push_back(std::move(p.solid));
  return out;
}

MassProperties link_mass(const std::vector<Mesh>& pieces, const Kinematics& k, double diag, double density) {
  std::vector<MassProperties> parts;
  for (const Mesh& m : pieces) parts.push_back(solid_mass(m, density));
  MassProperties total = combine(parts);
  if (total.mass > 0) return total;
  Box cube;  // no geometry: a small cube at the shape's centre
  const Aabb b = shape_box(k);
  cube.c = b.lo.allFinite() ? Vec3f(0.5f * (b.lo + b.hi)) : Vec3f::Zero();
  cube.z = Vec3f::Constant(static_cast<float>(0.005 * diag));
  return box_mass(cube, density);
}

}  // namespace

std::pair<double, double> joint_sweep(const KinJoint& j) {
  switch (j.type) {
    case KinJointType::kFixed: return {0.0, 0.0};
    case KinJointType::kContinuous: return {-std::numbers::pi, std::numbers::pi};
    default: return {j.lower, j.upper};
  }
}

std::vector<Eigen::Isometry3d> link_poses(const Kinematics& k, std::span<const double> q) {
  if (q.size() != k.joints.size()) bad(std::to_string(q.size()) + " joint values for " + std::to_string(k.joints.size()) + " joints");
  std::vector<int32_t> above(k.links.size(), -1);
  for (size_t j = 0; j < k.joints.size(); ++j) above[static_cast<size_t>(k.joints[j].child)] = static_cast<int32_t>(j);
  std::vector<Eigen::Isometry3d> T(k.links.size(), Eigen::Isometry3d::Identity());
  std::vector<char> done(k.links.size(), 0);
  auto pose = [&](auto&& self, size_t l) -> const Eigen::Isometry3d& {
    if (done[l]) return T[l];
    if (const int32_t j = above[l]; j >= 0) {
      const KinJoint& jt = k.joints[static_cast<size_t>(j)];
      const double v = q[static_cast<size_t>(j)];
      Eigen::Isometry3d J = Eigen::Isometry3d::Identity();
      const Vec3d a = jt.axis.normalized();
      if (jt.type == KinJointType::kPrismatic) J.translate(v * a);
      else if (jt.type != KinJointType::kFixed)
        J = Eigen::Translation3d(jt.origin) * Eigen::AngleAxisd(v, a) * Eigen::Translation3d(-jt.origin);
      T[l] = self(self, static_cast<size_t>(jt.parent)) * J;
    }
    done[l] = 1;
    return T[l];
  };
  for (size_t l = 0; l < k.links.size(); ++l) pose(pose, l);
  return T;
}

std::vector<SimLink> sim_links(const Kinematics& k, const SimOptions& opt) {
  check_kinematics(k);
  if (!(opt.density > 0) || !(opt.min_thickness >= 0) || !(opt.cavity_tolerance >= 0) || opt.max_split_depth < 0 ||
      opt.max_splits < 0 || opt.sweep_steps < 1 || opt.samples < 1)
    bad("options out of range (density > 0, thickness and tolerance >= 0, pieces, steps, samples >= 1)");
  const double diag = shape_diagonal(k);
  std::vector<SimLink> out(k.links.size());
  std::vector<PointsD> samples(k.links.size());
  for (size_t l = 0; l < k.links.size(); ++l) {
    out[l].visual = repair_mesh(k.links[l].mesh);
    if (out[l].visual.F.rows() == 0) continue;
    Rng rng(opt.seed * 1000003ULL + l);
    samples[l] = sample_surface(out[l].visual, opt.samples, rng).cast<double>();
  }
  parallel_for(0, static_cast<int64_t>(k.links.size()), [&](int64_t i) {
    const size_t l = static_cast<size_t>(i);
    if (out[l].visual.F.rows() > 0)
      out[l].collision = collision_pieces(out[l].visual, intruders(k, l, samples, opt.sweep_steps), opt, diag);
    out[l].mass = link_mass(out[l].collision, k, diag, opt.density);
  });
  return out;
}

namespace {

void put_obj(const std::filesystem::path& file, const Mesh& m) {
  std::filesystem::path tmp = file;
  tmp += ".tmp";
  write_obj(tmp, m);
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error("[export] cannot rename " + tmp.string() + " to " + file.string());
  }
}

}  // namespace

std::vector<std::filesystem::path> write_model(const std::filesystem::path& dir, const Kinematics& k,
                                               const ModelFormats& formats) {
  const std::vector<SimLink> sim = sim_links(k, formats.sim);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error("[export] cannot create " + dir.string() + ": " + ec.message());
  std::vector<LinkFiles> files(k.links.size());
  std::vector<std::filesystem::path> models, meshes;
  if (formats.urdf) models.push_back(dir / (k.name + ".urdf"));
  if (formats.mjcf) models.push_back(dir / (k.name + ".xml"));
  for (size_t l = 0; l < k.links.size(); ++l) {
    const std::string stem = k.name + "_" + k.links[l].name;
    files[l].mass = sim[l].mass;
    if (sim[l].visual.F.rows() > 0) {
      files[l].visual = stem + ".obj";
      meshes.push_back(dir / files[l].visual);
      put_obj(meshes.back(), sim[l].visual);
    }
    for (size_t c = 0; c < sim[l].collision.size(); ++c) {
      files[l].collision.push_back(stem + "_c" + std::to_string(c) + ".obj");
      meshes.push_back(dir / files[l].collision.back());
      put_obj(meshes.back(), sim[l].collision[c]);
    }
  }
  // The models last: a reader that finds one finds its meshes too.
  if (formats.urdf) write_file_durable(dir / (k.name + ".urdf"), urdf_xml(k, files));
  if (formats.mjcf) write_file_durable(dir / (k.name + ".xml"), mjcf_xml(k, files));
  models.insert(models.end(), meshes.begin(), meshes.end());
  return models;
}

}  // namespace ukmd::pipeline
