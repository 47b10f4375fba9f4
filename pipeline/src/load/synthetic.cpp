#include "ukmd/pipeline/load/synthetic.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "ukmd/pipeline/load/pose.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

std::string_view to_string(SynthCategory c) {
  switch (c) {
    case SynthCategory::kCabinet:
      return "cabinet";
    case SynthCategory::kLaptop:
      return "laptop";
    case SynthCategory::kBox:
      return "box";
    case SynthCategory::kBucket:
      return "bucket";
  }
  return "?";
}

std::string_view model_cat(SynthCategory c) {
  switch (c) {
    case SynthCategory::kCabinet:
      return "StorageFurniture";
    case SynthCategory::kLaptop:
      return "Laptop";
    case SynthCategory::kBox:
      return "Box";
    case SynthCategory::kBucket:
      return "Bucket";
  }
  return "?";
}

SynthCategory synth_category_from_string(std::string_view s) {
  auto lower = [](std::string_view v) {
    std::string o(v);
    for (char& ch : o) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    return o;
  };
  const std::string l = lower(s);
  for (SynthCategory c : kAllSynthCategories)
    if (l == to_string(c) || l == lower(model_cat(c))) return c;
  throw std::invalid_argument("[pipeline] unknown synthetic category '" + std::string(s) +
                              "' (cabinet, laptop, box, bucket)");
}

GroundTruth expected_ground_truth(const SynthEntry& e) {
  GroundTruth g;
  if (e.joint == "hinge") {
    g.type = MotionType::kRotation;
  } else if (e.joint == "slider") {
    g.type = MotionType::kTranslation;
  } else {
    return g;
  }
  g.axis = e.direction.normalized();
  g.center = e.origin;
  g.no_limit = e.no_limit;
  if (g.type == MotionType::kRotation) {
    if (e.no_limit) {
      g.min = -2.0 * std::numbers::pi;
      g.max = 2.0 * std::numbers::pi;
    } else {
      const double a = hinge_limit_radians(e.limit_a), b = hinge_limit_radians(e.limit_b);
      g.min = std::min(a, b);
      g.max = std::max(a, b);
    }
  } else {
    g.min = std::min(e.limit_a, e.limit_b);
    g.max = std::max(e.limit_a, e.limit_b);
  }
  return g;
}

// ---------------------------------------------------------------------------------------------
// Primitives

Mesh box_mesh(const Vec3f& lo, const Vec3f& hi) {
  Mesh m;
  m.V.resize(8, 3);
  for (int c = 0; c < 8; ++c)
    m.V.row(c) << ((c & 1) ? hi.x() : lo.x()), ((c & 2) ? hi.y() : lo.y()), ((c & 4) ? hi.z() : lo.z());
  // Corner c = x + 2y + 4z; quads listed counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  m.F.resize(12, 3);
  for (int q = 0; q < 6; ++q) {
    m.F.row(2 * q) << quads[q][0], quads[q][1], quads[q][2];
    m.F.row(2 * q + 1) << quads[q][0], quads[q][2], quads[q][3];
  }
  return m;
}

Mesh cylinder_mesh(const Vec3f& c, float r, float h, int segments, bool bottom, bool top) {
  Mesh m;
  const int n = std::max(segments, 3);
  m.V.resize(2 * n + 2, 3);
  for (int i = 0; i < n; ++i) {
    const double phi = 2.0 * std::numbers::pi * i / n;
    const float x = c.x() + r * static_cast<float>(std::cos(phi)), z = c.z() + r * static_cast<float>(std::sin(phi));
    m.V.row(i) << x, c.y(), z;
    m.V.row(n + i) << x, c.y() + h, z;
  }
  m.V.row(2 * n) << c.x(), c.y(), c.z();
  m.V.row(2 * n + 1) << c.x(), c.y() + h, c.z();
  std::vector<Eigen::Vector3i> f;
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    f.emplace_back(i, n + i, n + j);
    f.emplace_back(i, n + j, j);
    if (bottom) f.emplace_back(2 * n, i, j);
    if (top) f.emplace_back(2 * n + 1, n + j, n + i);
  }
  m.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t k = 0; k < f.size(); ++k) m.F.row(static_cast<Eigen::Index>(k)) = f[k].transpose();
  return m;
}

Mesh tube_mesh(const Points& path, float r, int sides) {
  const Eigen::Index n = path.rows();
  if (n < 2) throw std::invalid_argument("[pipeline] tube_mesh needs >= 2 path points");
  sides = std::max(sides, 3);
  Mesh m;
  m.V.resize(n * sides + 2, 3);
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index a = std::max<Eigen::Index>(k - 1, 0), b = std::min<Eigen::Index>(k + 1, n - 1);
    const Vec3f T = (path.row(b) - path.row(a)).transpose().normalized();
    const Vec3f ref = std::abs(T.z()) > 0.9f ? Vec3f::UnitX() : Vec3f::UnitZ();
    const Vec3f N = (ref - ref.dot(T) * T).normalized(), B = T.cross(N);
    for (int s = 0; s < sides; ++s) {
      const double th = 2.0 * std::numbers::pi * s / sides;
      m.V.row(k * sides + s) =
          path.row(k) + r * (static_cast<float>(std::cos(th)) * N + static_cast<float>(std::sin(th)) * B).transpose();
    }
  }
  m.V.row(n * sides) = path.row(0);
  m.V.row(n * sides + 1) = path.row(n - 1);
  std::vector<Eigen::Vector3i> f;
  for (Eigen::Index k = 0; k + 1 < n; ++k)
    for (int s = 0; s < sides; ++s) {
      const int t = (s + 1) % sides;
      const int a = static_cast<int>(k * sides + s), b = static_cast<int>(k * sides + t);
      const int c = static_cast<int>((k + 1) * sides + t), d = static_cast<int>((k + 1) * sides + s);
      f.emplace_back(a, b, c);
      f.emplace_back(a, c, d);
    }
  for (int s = 0; s < sides; ++s) {
    const int t = (s + 1) % sides;
    f.emplace_back(static_cast<int>(n * sides), t, s);
    f.emplace_back(static_cast<int>(n * sides + 1), static_cast<int>((n - 1) * sides + s),
                   static_cast<int>((n - 1) * sides + t));
  }
  m.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t k = 0; k < f.size(); ++k) m.F.row(static_cast<Eigen::Index>(k)) = f[k].transpose();
  return m;
}

void rotate_mesh(Mesh& m, const Vec3d& axis, const Vec3d& center, double angle) {
  rotate_points(m.V, axis, center, angle);
}

// ---------------------------------------------------------------------------------------------
// Categories

namespace {

constexpr float kT = 0.02f;     // panel thickness
constexpr float kGap = 0.004f;  // clearance between moving parts and the body

float U(Rng& rng, double lo, double hi) { return static_cast<float>(rng.uniform(lo, hi)); }
bool coin(Rng& rng, double p = 0.5) { return rng.uniform() < p; }
const char* static_joint(Rng& rng) {
  const double u = rng.uniform();
  return u < 0.6 ? "heavy" : (u < 0.85 ? "free" : "static");
}

SynthEntry hinge(std::string name, const Vec3d& origin, Vec3d dir, double a_deg, double b_deg, Rng& rng) {
  SynthEntry e;
  e.name = std::move(name);
  e.joint = "hinge";
  if (coin(rng, 0.3)) {  // the same joint written with the opposite axis sign
    dir = -dir;
    std::swap(a_deg, b_deg);
    a_deg = -a_deg;
    b_deg = -b_deg;
  }
  if (coin(rng)) std::swap(a_deg, b_deg);  // limits are unordered in the data
  e.origin = origin;
  e.direction = dir.normalized();
  e.limit_a = a_deg == 0.0 ? 0.0 : a_deg;  // avoid writing -0
  e.limit_b = b_deg == 0.0 ? 0.0 : b_deg;
  return e;
}

SynthEntry slider(std::string name, const Vec3d& origin, Vec3d dir, double a, double b, Rng& rng) {
  SynthEntry e;
  e.name = std::move(name);
  e.joint = "slider";
  if (coin(rng, 0.3)) {
    dir = -dir;
    std::swap(a, b);
    a = -a;
    b = -b;
  }
  if (coin(rng)) std::swap(a, b);
  e.origin = origin;
  e.direction = dir.normalized();
  e.limit_a = a == 0.0 ? 0.0 : a;
  e.limit_b = b == 0.0 ? 0.0 : b;
  e.new_slider_form = coin(rng, 0.4);
  return e;
}

SynthShape make_cabinet(Rng& rng) {
  SynthShape s;
  const float W = U(rng, 0.6, 1.4), H = U(rng, 0.5, 1.6), D = U(rng, 0.35, 0.7);
  const int cols = 1 + static_cast<int>(rng.below(W > 0.9f ? 3 : 2));
  SynthEntry body;
  body.name = "cabinet_frame";
  body.joint = static_joint(rng);
  body.ids_name_leaves = coin(rng);
  const float x0 = -W / 2, x1 = W / 2, z0 = -D / 2, z1 = D / 2;
  body.pieces.emplace_back("bottom_panel", box_mesh({x0, 0, z0}, {x1, kT, z1}));
  body.pieces.emplace_back("top_panel", box_mesh({x0, H - kT, z0}, {x1, H, z1}));
  body.pieces.emplace_back("side_panel", box_mesh({x0, 0, z0}, {x0 + kT, H, z1}));
  body.pieces.emplace_back("side_panel", box_mesh({x1 - kT, 0, z0}, {x1, H, z1}));
  body.pieces.emplace_back("back_panel", box_mesh({x0, 0, z0}, {x1, H, z0 + kT}));
  const float cw = (W - 2 * kT) / static_cast<float>(cols);
  for (int c = 1; c < cols; ++c) {
    const float x = x0 + kT + cw * static_cast<float>(c);
    body.pieces.emplace_back("vertical_divider", box_mesh({x - kT / 2, kT, z0 + kT}, {x + kT / 2, H - kT, z1}));
  }
  s.entries.push_back(std::move(body));
  const float y_lo = kT, y_hi = H - kT;
  for (int c = 0; c < cols; ++c) {
    const float cx0 = x0 + kT + cw * static_cast<float>(c), cx1 = cx0 + cw;
    if (coin(rng)) {  // a door in front of the opening
      const bool left = coin(rng);
      const float dx0 = cx0 + kGap, dx1 = cx1 - kGap, dz0 = z1 + kGap, dz1 = z1 + kGap + kT;
      const float hx = left ? dx1 - 0.06f : dx0 + 0.04f;  // handle near the free edge
      const float hy = 0.5f * (y_lo + y_hi);
      const double open = rng.uniform(90.0, 170.0);
      const Vec3d origin(left ? dx0 : dx1, 0.0, 0.5 * (dz0 + dz1));
      // About +Y, a left-hinged door swings out (+Z) for negative angles, a right-hinged one for
      // positive angles.
      SynthEntry door = hinge("door", origin, Vec3d::UnitY(), 0.0, left ? -open : open, rng);
      door.parent = 0;
      door.ids_name_leaves = coin(rng);
      door.pieces.emplace_back("door_surface", box_mesh({dx0, y_lo + kGap, dz0}, {dx1, y_hi - kGap, dz1}));
      door.pieces.emplace_back("handle", box_mesh({hx, hy - 0.06f, dz1}, {hx + 0.02f, hy + 0.06f, dz1 + 0.025f}));
      s.entries.push_back(std::move(door));
    } else {  // a stack of drawers
      const int k = 1 + static_cast<int>(rng.below(3));
      const float dh = (y_hi - y_lo) / static_cast<float>(k);
      const float depth = 0.8f * (D - kT);
      for (int d = 0; d < k; ++d) {
        const float y0 = y_lo + dh * static_cast<float>(d) + kGap, y1 = y0 + dh - 2 * kGap;
        const float dx0 = cx0 + kGap, dx1 = cx1 - kGap, fz = z1 - kT, bz = z1 - depth;
        const double travel = depth * rng.uniform(0.6, 0.9);
        const Vec3d origin(0.5 * (dx0 + dx1), 0.5 * (y0 + y1), z1);
        SynthEntry dr = slider("drawer", origin, Vec3d::UnitZ(), 0.0, travel, rng);
        dr.parent = 0;
        dr.ids_name_leaves = coin(rng);
        dr.pieces.emplace_back("drawer_front", box_mesh({dx0, y0, fz}, {dx1, y1, z1}));
        dr.pieces.emplace_back("drawer_bottom", box_mesh({dx0 + kT, y0, bz}, {dx1 - kT, y0 + kT, fz}));
        dr.pieces.emplace_back("drawer_side", box_mesh({dx0, y0, bz}, {dx0 + kT, 0.6f * y0 + 0.4f * y1, fz}));
        dr.pieces.emplace_back("drawer_side", box_mesh({dx1 - kT, y0, bz}, {dx1, 0.6f * y0 + 0.4f * y1, fz}));
        dr.pieces.emplace_back("drawer_back", box_mesh({dx0, y0, bz}, {dx1, 0.6f * y0 + 0.4f * y1, bz + kT}));
        const float hx = 0.5f * (dx0 + dx1), hy = 0.5f * (y0 + y1);
        dr.pieces.emplace_back("handle", box_mesh({hx - 0.06f, hy - 0.01f, z1}, {hx + 0.06f, hy + 0.01f, z1 + 0.025f}));
        s.entries.push_back(std::move(dr));
      }
    }
  }
  return s;
}

SynthShape make_laptop(Rng& rng) {
  SynthShape s;
  const float W = U(rng, 0.8, 1.2), D = W * U(rng, 0.65, 0.75), tb = U(rng, 0.03, 0.05), tl = U(rng, 0.015, 0.025);
  SynthEntry base;
  base.name = "base_side";
  base.joint = static_joint(rng);
  base.ids_name_leaves = false;  // the entry names its internal node: objs come from the subtree
  base.pieces.emplace_back("base_frame", box_mesh({-W / 2, 0, -D / 2}, {W / 2, tb - 0.004f, D / 2}));
  base.pieces.emplace_back("keyboard", box_mesh({-0.45f * W, tb - 0.004f, -0.4f * D}, {0.45f * W, tb, 0.1f * D}));
  const double rest = rng.uniform(80.0, 120.0), further = rng.uniform(0.0, 40.0);
  const Vec3d origin(0.0, tb, -D / 2);
  // About +X, the closed lid (extending to +Z from the back hinge) lifts for negative angles;
  // at rest it is open by `rest` degrees: closing is +rest, opening further is -further.
  SynthEntry lid = hinge("screen_side", origin, Vec3d::UnitX(), rest, -further, rng);
  lid.parent = 0;
  lid.ids_name_leaves = coin(rng);
  Mesh panel = box_mesh({-W / 2, tb, -D / 2}, {W / 2, tb + tl, D / 2});
  Mesh screen = box_mesh({-0.45f * W, tb + tl, -0.45f * D}, {0.45f * W, tb + tl + 0.003f, 0.45f * D});
  rotate_mesh(panel, Vec3d::UnitX(), origin, -rest * std::numbers::pi / 180.0);
  rotate_mesh(screen, Vec3d::UnitX(), origin, -rest * std::numbers::pi / 180.0);
  lid.pieces.emplace_back("screen_frame", std::move(panel));
  lid.pieces.emplace_back("screen", std::move(screen));
  s.entries.push_back(std::move(base));
  s.entries.push_back(std::move(lid));
  return s;
}

SynthShape make_box(Rng& rng) {
  SynthShape s;
  const float W = U(rng, 0.5, 1.0), D = U(rng, 0.5, 1.0), H = U(rng, 0.3, 0.8);
  SynthEntry body;
  body.name = "box_body";
  body.joint = static_joint(rng);
  body.ids_name_leaves = coin(rng);
  body.pieces.emplace_back("bottom", box_mesh({-W / 2, 0, -D / 2}, {W / 2, kT, D / 2}));
  body.pieces.emplace_back("wall", box_mesh({-W / 2, 0, -D / 2}, {-W / 2 + kT, H, D / 2}));
  body.pieces.emplace_back("wall", box_mesh({W / 2 - kT, 0, -D / 2}, {W / 2, H, D / 2}));
  body.pieces.emplace_back("wall", box_mesh({-W / 2, 0, -D / 2}, {W / 2, H, -D / 2 + kT}));
  body.pieces.emplace_back("wall", box_mesh({-W / 2, 0, D / 2 - kT}, {W / 2, H, D / 2}));
  s.entries.push_back(std::move(body));
  if (coin(rng, 0.7)) {  // one lid hinged on the back edge: about +X it opens for negative angles
    const double open = rng.uniform(90.0, 180.0);
    SynthEntry lid = hinge("lid", Vec3d(0.0, H, -D / 2), Vec3d::UnitX(), 0.0, -open, rng);
    lid.parent = 0;
    lid.ids_name_leaves = coin(rng);
    lid.pieces.emplace_back("lid_surface", box_mesh({-W / 2, H, -D / 2}, {W / 2, H + kT, D / 2}));
    lid.pieces.emplace_back("knob", box_mesh({-0.05f, H + kT, D / 2 - 0.06f}, {0.05f, H + kT + 0.02f, D / 2 - 0.02f}));
    s.entries.push_back(std::move(lid));
  } else {  // two flaps hinged on the side walls (about +Z: the left one opens positive)
    for (int side = 0; side < 2; ++side) {
      const bool left = side == 0;
      const double open = rng.uniform(90.0, 180.0);
      const float hx = left ? -W / 2 : W / 2;
      SynthEntry flap =
          hinge(left ? "left_flap" : "right_flap", Vec3d(hx, H, 0.0), Vec3d::UnitZ(), 0.0, left ? open : -open, rng);
      flap.parent = 0;
      flap.ids_name_leaves = coin(rng);
      const float fx0 = left ? -W / 2 : kGap / 2, fx1 = left ? -kGap / 2 : W / 2;
      flap.pieces.emplace_back("flap", box_mesh({fx0, H, -D / 2}, {fx1, H + kT, D / 2}));
      s.entries.push_back(std::move(flap));
    }
  }
  return s;
}

SynthShape make_bucket(Rng& rng) {
  SynthShape s;
  const float r = U(rng, 0.3, 0.5), h = U(rng, 0.5, 1.0);
  SynthEntry body;
  body.name = "bucket_body";
  body.joint = static_joint(rng);
  body.ids_name_leaves = coin(rng);
  body.pieces.emplace_back("wall", cylinder_mesh({0, 0, 0}, r, h, 32, false, false));
  body.pieces.emplace_back("bottom", cylinder_mesh({0, 0, 0}, r, kT, 32, true, true));
  const float ya = h - 0.05f;
  const double fall = rng.uniform(70.0, 90.0);
  SynthEntry handle = hinge("handle", Vec3d(0.0, ya, 0.0), Vec3d::UnitX(), -fall, fall, rng);
  handle.no_limit = coin(rng, 0.2);
  handle.parent = 0;
  const int n = 17;
  Points arc(n, 3);
  for (int k = 0; k < n; ++k) {
    const double phi = std::numbers::pi * k / (n - 1);
    arc.row(k) << r * static_cast<float>(std::cos(phi)), ya + r * static_cast<float>(std::sin(phi)), 0.0f;
  }
  handle.pieces.emplace_back("handle", tube_mesh(arc, 0.012f, 6));
  s.entries.push_back(std::move(body));
  s.entries.push_back(std::move(handle));
  return s;
}

json vec_json(const Vec3d& v) { return json::array({v.x(), v.y(), v.z()}); }

void write_file(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw std::runtime_error("[pipeline] cannot write " + p.string());
}

}  // namespace

SynthShape make_synthetic_shape(SynthCategory c, const std::string& id, Rng& rng) {
  SynthShape s;
  switch (c) {
    case SynthCategory::kCabinet:
      s = make_cabinet(rng);
      break;
    case SynthCategory::kLaptop:
      s = make_laptop(rng);
      break;
    case SynthCategory::kBox:
      s = make_box(rng);
      break;
    case SynthCategory::kBucket:
      s = make_bucket(rng);
      break;
  }
  s.id = id;
  s.category = c;
  return s;
}

void write_synthetic_shape(const SynthShape& shape, const fs::path& dir) {
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  fs::create_directories(parent);
  const fs::path tmp = parent / ("." + dir.filename().string() + ".tmp");
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp / "textured_objs");

  json root_node = {{"text", std::string(model_cat(shape.category))},
                    {"name", std::string(to_string(shape.category))},
                    {"id", 0},
                    {"children", json::array()}};
  json mobility = json::array();
  int32_t next_node = 1;
  int obj = 0;
  for (size_t i = 0; i < shape.entries.size(); ++i) {
    const SynthEntry& e = shape.entries[i];
    json entry_node = {{"text", e.name}, {"name", e.name}, {"id", next_node++}, {"children", json::array()}};
    json parts = json::array();
    for (const auto& [leaf_name, mesh] : e.pieces) {
      const std::string obj_name = "new-" + std::to_string(obj++);
      write_obj(tmp / "textured_objs" / (obj_name + ".obj"), mesh);
      const int32_t leaf_id = next_node++;
      entry_node["children"].push_back(
          {{"text", leaf_name}, {"name", leaf_name}, {"id", leaf_id}, {"objs", json::array({obj_name})}});
      if (e.ids_name_leaves) parts.push_back({{"id", leaf_id}, {"name", leaf_name}, {"children", json::array()}});
    }
    if (!e.ids_name_leaves) parts.push_back({{"id", entry_node["id"]}, {"name", e.name}, {"children", json::array()}});
    json jd = json::object();
    if (e.joint == "hinge" || e.joint == "slider") {
      json limit = {{"a", e.limit_a}, {"b", e.limit_b}, {"noLimit", e.no_limit}};
      if (e.new_slider_form) {
        limit["rotates"] = false;
        limit["noRotationLimit"] = false;
        limit["rotationLimit"] = 0;
      }
      jd = {{"axis", {{"origin", vec_json(e.origin)}, {"direction", vec_json(e.direction)}}}, {"limit", limit}};
    }
    mobility.push_back({{"id", static_cast<int>(i)},
                        {"parent", e.parent},
                        {"joint", e.joint},
                        {"name", e.name},
                        {"parts", parts},
                        {"jointData", jd}});
    root_node["children"].push_back(std::move(entry_node));
  }
  const json meta = {{"model_cat", std::string(model_cat(shape.category))},
                     {"anno_id", shape.id},
                     {"model_id", "synthetic-" + shape.id},
                     {"version", "3"},
                     {"source", "ukmd synthetic generator"}};
  write_file(tmp / "mobility_v2.json", mobility.dump(1));
  write_file(tmp / "result.json", json::array({root_node}).dump());
  write_file(tmp / "meta.json", meta.dump());
  fs::remove_all(dir, ec);
  fs::rename(tmp, dir);
}

std::vector<SynthShape> write_synthetic_collection(SynthCategory c, int count, uint64_t seed, const fs::path& out) {
  if (count < 0 || count > 9999) throw std::invalid_argument("[pipeline] synthetic count must be in 0..9999");
  const Rng base(seed);
  std::vector<SynthShape> shapes;
  for (int i = 0; i < count; ++i) {
    Rng r = base.split(static_cast<uint64_t>(i));
    const std::string id = std::to_string(900000 + 10000 * (static_cast<int>(c) + 1) + i);
    shapes.push_back(make_synthetic_shape(c, id, r));
    write_synthetic_shape(shapes.back(), out / std::string(model_cat(c)) / id);
  }
  return shapes;
}

}  // namespace ukmd::pipeline
