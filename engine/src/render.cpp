#include "ukmd/engine/render.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <system_error>

#include <Eigen/Geometry>

#include <embree3/rtcore.h>

#include "ukmd/engine/bvh.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/file.h"
#include "ukmd/engine/parallel.h"

// stb_image_write is compiled here and only here. STATIC keeps its functions and its three
// tuning variables file-local; those variables are never written (stb's defaults: PNG level 8),
// so concurrent encodes share no mutable state.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#endif
#include <stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace ukmd {
namespace {

struct SceneDeleter {
  void operator()(RTCSceneTy* s) const { rtcReleaseScene(s); }
};
struct GeometryDeleter {
  void operator()(RTCGeometryTy* g) const { rtcReleaseGeometry(g); }
};
using ScenePtr = std::unique_ptr<RTCSceneTy, SceneDeleter>;
using GeometryPtr = std::unique_ptr<RTCGeometryTy, GeometryDeleter>;

// A committed Embree scene with one triangle geometry per non-empty mesh; colour_of[geomID] is
// that mesh's colour.
struct ColouredScene {
  ScenePtr scene;
  std::vector<Color> colour_of;
};

ColouredScene build_scene(const EmbreeDevice& device, std::span<const SceneMesh> meshes) {
  RTCDevice dev = static_cast<RTCDevice>(device.handle());
  ColouredScene out;
  out.scene.reset(rtcNewScene(dev));
  device.throw_if_error("rtcNewScene (render)");
  rtcSetSceneFlags(out.scene.get(), RTC_SCENE_FLAG_ROBUST);
  for (const SceneMesh& sm : meshes) {
    const Mesh& m = sm.mesh;
    if (m.F.rows() == 0) continue;
    check_mesh(m, "[render]");
    GeometryPtr geom(rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE));
    device.throw_if_error("rtcNewGeometry (render)");
    // Buffers made by rtcSetNewGeometryBuffer carry the padding Embree's SIMD loads need.
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                          3 * sizeof(float), static_cast<size_t>(m.V.rows())));
    auto* f = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                             3 * sizeof(uint32_t), static_cast<size_t>(m.F.rows())));
    device.throw_if_error("rtcSetNewGeometryBuffer (render)");
    std::memcpy(v, m.V.data(), sizeof(float) * 3 * static_cast<size_t>(m.V.rows()));
    for (int64_t i = 0; i < m.F.size(); ++i) f[i] = static_cast<uint32_t>(m.F.data()[i]);
    rtcCommitGeometry(geom.get());
    const unsigned id = rtcAttachGeometry(out.scene.get(), geom.get());
    device.throw_if_error("rtcAttachGeometry (render)");
    if (out.colour_of.size() <= id) out.colour_of.resize(id + 1);
    out.colour_of[id] = sm.color;
  }
  rtcCommitScene(out.scene.get());
  device.throw_if_error("rtcCommitScene (render)");
  return out;
}

// Orthonormal camera basis: forward (eye -> target), right, up.
struct Basis {
  Vec3f fwd, right, up;
};
Basis camera_basis(const Camera& c) {
  Basis b;
  b.fwd = (c.target - c.eye).normalized();
  Vec3f r = b.fwd.cross(c.up);
  if (r.squaredNorm() < 1e-12f) r = b.fwd.cross(std::abs(b.fwd.y()) < 0.9f ? Vec3f::UnitY() : Vec3f::UnitX());
  b.right = r.normalized();
  b.up = b.right.cross(b.fwd);
  return b;
}

uint8_t to_byte(float v) { return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }

void check_options(const RenderOptions& o) {
  UKMD_CHECK(o.width > 0 && o.height > 0, "[render] image size must be positive: " << o.width << "x" << o.height);
  UKMD_CHECK(o.samples_per_side >= 1 && o.samples_per_side <= 16,
             "[render] samples_per_side must be in [1, 16]: " << o.samples_per_side);
}

Aabb union_box(const Aabb& a, const Aabb& b) { return {a.lo.cwiseMin(b.lo), a.hi.cwiseMax(b.hi)}; }
Aabb empty_box() {
  const float inf = std::numeric_limits<float>::infinity();
  return {Vec3f::Constant(inf), Vec3f::Constant(-inf)};
}
Aabb bounds_of(std::span<const SceneMesh> meshes) {
  Aabb b = empty_box();
  for (const SceneMesh& m : meshes)
    if (m.mesh.F.rows() > 0) b = union_box(b, bounding_box(m.mesh));
  return b;
}
bool is_empty(const Aabb& b) { return !(b.lo.array() <= b.hi.array()).all(); }

// 5x7 bitmap font: 7 rows per glyph, bit 4 is the leftmost column.
struct Glyph {
  char c;
  std::array<uint8_t, 7> rows;
};
constexpr std::array<Glyph, 52> kFont = {{
    {' ', {0, 0, 0, 0, 0, 0, 0}},
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}},
    {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}},
    {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}},
    {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}},
    {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}},
    {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
    {'A', {0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11}},
    {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}},
    {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}},
    {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}},
    {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}},
    {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}},
    {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}},
    {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}},
    {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}},
    {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}},
    {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {'.', {0, 0, 0, 0, 0, 0x0C, 0x0C}},
    {',', {0, 0, 0, 0, 0x0C, 0x04, 0x08}},
    {':', {0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0}},
    {';', {0, 0x0C, 0x0C, 0, 0x0C, 0x04, 0x08}},
    {'-', {0, 0, 0, 0x1F, 0, 0, 0}},
    {'_', {0, 0, 0, 0, 0, 0, 0x1F}},
    {'/', {0, 0x01, 0x02, 0x04, 0x08, 0x10, 0}},
    {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}},
    {'+', {0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0}},
    {'#', {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A}},
    {'=', {0, 0, 0x1F, 0, 0x1F, 0, 0}},
    {'<', {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02}},
    {'>', {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08}},
}};
constexpr std::array<uint8_t, 7> kUnknownGlyph = {0x0E, 0x11, 0x01, 0x02, 0x04, 0, 0x04};  // '?'
constexpr int kGlyphW = 5, kGlyphH = 7, kGlyphAdvance = 6;

const std::array<uint8_t, 7>& glyph(char c) {
  if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  for (const Glyph& g : kFont)
    if (g.c == c) return g.rows;
  return kUnknownGlyph;
}

void fill(Image& img, Color c) {
  const uint8_t px[3] = {to_byte(c.r), to_byte(c.g), to_byte(c.b)};
  for (size_t i = 0; i < img.rgb.size(); i += 3) std::memcpy(&img.rgb[i], px, 3);
}

void blit(Image& dst, const Image& src, int x0, int y0) {
  for (int y = 0; y < src.height; ++y) {
    const int ty = y0 + y;
    if (ty < 0 || ty >= dst.height) continue;
    const int xa = std::max(0, -x0), xb = std::min(src.width, dst.width - x0);
    if (xb > xa) std::memcpy(dst.at(x0 + xa, ty), src.at(xa, y), 3 * static_cast<size_t>(xb - xa));
  }
}

}  // namespace

Image::Image(int w, int h, Color fill_colour) : width(w), height(h) {
  UKMD_CHECK(w >= 0 && h >= 0, "[render] negative image size " << w << "x" << h);
  rgb.resize(3 * static_cast<size_t>(w) * static_cast<size_t>(h));
  fill(*this, fill_colour);
}

Eigen::Vector2f Camera::project(const Vec3f& p, int w, int h) const {
  const Basis b = camera_basis(*this);
  const Vec3f d = p - eye;
  const float z = d.dot(b.fwd);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  if (!(z > 0)) return {nan, nan};
  const float t = std::tan(fov_y_deg * std::numbers::pi_v<float> / 360.0f);
  const float aspect = static_cast<float>(w) / static_cast<float>(h);
  const float nx = d.dot(b.right) / (z * t * aspect), ny = d.dot(b.up) / (z * t);
  return {(nx + 1.0f) * 0.5f * static_cast<float>(w), (1.0f - ny) * 0.5f * static_cast<float>(h)};
}

namespace {

// A camera looking at the centre of `bounds` from `view_dir`, at the smallest distance that keeps
// every point visited by for_each_point(f) inside the frame.
template <class ForEachPoint>
Camera fit_camera_to(const Aabb& bounds, ForEachPoint&& for_each_point, int w, int h, const Vec3f& view_dir,
                     float fov_y_deg, float margin) {
  UKMD_CHECK(w > 0 && h > 0, "[render] image size must be positive: " << w << "x" << h);
  UKMD_CHECK(view_dir.squaredNorm() > 0, "[render] zero view direction");
  UKMD_CHECK(fov_y_deg > 0 && fov_y_deg < 180, "[render] field of view out of (0, 180): " << fov_y_deg);
  UKMD_CHECK(margin >= 0 && margin < 1, "[render] margin out of [0, 1): " << margin);
  Camera cam;
  cam.fov_y_deg = fov_y_deg;
  const Vec3f back = view_dir.normalized();
  if (is_empty(bounds)) {
    cam.target = Vec3f::Zero();
    cam.eye = back * 3.0f;
    return cam;
  }
  cam.target = 0.5f * (bounds.lo + bounds.hi);
  cam.eye = cam.target + back;  // only the direction matters for the basis
  const Basis b = camera_basis(cam);
  const float ty = std::tan(fov_y_deg * std::numbers::pi_v<float> / 360.0f) * (1.0f - margin);
  const float tx = ty * static_cast<float>(w) / static_cast<float>(h);
  // A point at camera offsets (x, y, z) from the target (z towards the eye) is inside the frame
  // when the eye distance d satisfies |x| <= tx (d - z) and |y| <= ty (d - z).
  float d = 0.0f;
  for_each_point([&](const Vec3f& p) {
    const Vec3f o = p - cam.target;
    const float z = -o.dot(b.fwd);
    d = std::max({d, z + std::abs(o.dot(b.right)) / tx, z + std::abs(o.dot(b.up)) / ty});
  });
  const float diag = (bounds.hi - bounds.lo).norm();
  d = std::max(d, 1e-3f * std::max(diag, 1e-3f));  // a point-like scene still gets a camera
  cam.eye = cam.target + back * d;
  return cam;
}

}  // namespace

Camera fit_camera(const Aabb& bounds, int w, int h, const Vec3f& view_dir, float fov_y_deg, float margin) {
  auto corners = [&](auto&& f) {
    for (int k = 0; k < 8; ++k)
      f(Vec3f((k & 1) ? bounds.hi.x() : bounds.lo.x(), (k & 2) ? bounds.hi.y() : bounds.lo.y(),
              (k & 4) ? bounds.hi.z() : bounds.lo.z()));
  };
  return fit_camera_to(bounds, corners, w, h, view_dir, fov_y_deg, margin);
}

Camera fit_camera(std::span<const SceneMesh> meshes, int w, int h, const Vec3f& view_dir, float fov_y_deg,
                  float margin) {
  auto vertices = [&](auto&& f) {
    for (const SceneMesh& m : meshes)
      if (m.mesh.F.rows() > 0)
        for (int64_t i = 0; i < m.mesh.V.rows(); ++i) f(Vec3f(m.mesh.V.row(i).transpose()));
  };
  return fit_camera_to(bounds_of(meshes), vertices, w, h, view_dir, fov_y_deg, margin);
}

Image render(const EmbreeDevice& device, std::span<const SceneMesh> meshes, const Camera& camera,
             const RenderOptions& o) {
  check_options(o);
  UKMD_CHECK((camera.target - camera.eye).squaredNorm() > 0, "[render] camera eye equals target");
  const ColouredScene sc = build_scene(device, meshes);
  const Basis b = camera_basis(camera);
  const float ty = std::tan(camera.fov_y_deg * std::numbers::pi_v<float> / 360.0f);
  const float tx = ty * static_cast<float>(o.width) / static_cast<float>(o.height);
  // The key light sits above and to the left of the camera, so faces of a box read differently.
  const Vec3f key = (-b.fwd + 0.8f * b.up - 0.6f * b.right).normalized();
  const int n = o.samples_per_side;
  const float inv_samples = 1.0f / static_cast<float>(n * n);
  Image img(o.width, o.height, o.background);
  RTCScene scene = sc.scene.get();

  parallel_for(0, o.height, [&](int64_t y) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (int x = 0; x < o.width; ++x) {
      float acc[3] = {0, 0, 0};
      for (int sy = 0; sy < n; ++sy) {
        for (int sx = 0; sx < n; ++sx) {
          const float px = (static_cast<float>(x) + (static_cast<float>(sx) + 0.5f) / static_cast<float>(n)) /
                           static_cast<float>(o.width);
          const float py = (static_cast<float>(y) + (static_cast<float>(sy) + 0.5f) / static_cast<float>(n)) /
                           static_cast<float>(o.height);
          const Vec3f dir = (b.fwd + (2.0f * px - 1.0f) * tx * b.right + (1.0f - 2.0f * py) * ty * b.up).normalized();
          RTCRayHit rh;
          rh.ray.org_x = camera.eye.x();
          rh.ray.org_y = camera.eye.y();
          rh.ray.org_z = camera.eye.z();
          rh.ray.dir_x = dir.x();
          rh.ray.dir_y = dir.y();
          rh.ray.dir_z = dir.z();
          rh.ray.tnear = 0.0f;
          rh.ray.tfar = std::numeric_limits<float>::infinity();
          rh.ray.time = 0.0f;
          rh.ray.mask = ~0u;
          rh.ray.id = 0;
          rh.ray.flags = 0;
          rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
          rtcIntersect1(scene, &ctx, &rh);
          Color c = o.background;
          if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            Vec3f nrm(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
            const float len = nrm.norm();
            nrm = len > 0 ? Vec3f(nrm / len) : Vec3f(-dir);
            if (nrm.dot(dir) > 0) nrm = -nrm;  // two-sided: face the viewer
            const float shade =
                o.ambient + o.key * std::max(0.0f, nrm.dot(key)) + o.headlight * std::max(0.0f, -nrm.dot(dir));
            const Color base = sc.colour_of[rh.hit.geomID];
            c = {base.r * shade, base.g * shade, base.b * shade};
          }
          acc[0] += std::clamp(c.r, 0.0f, 1.0f);
          acc[1] += std::clamp(c.g, 0.0f, 1.0f);
          acc[2] += std::clamp(c.b, 0.0f, 1.0f);
        }
      }
      uint8_t* p = img.at(x, static_cast<int>(y));
      for (int k = 0; k < 3; ++k) p[k] = to_byte(acc[k] * inv_samples);
    }
  });
  return img;
}

Image render(const EmbreeDevice& device, std::span<const SceneMesh> meshes, const RenderOptions& o) {
  check_options(o);
  return render(device, meshes, fit_camera(meshes, o.width, o.height), o);
}

Mesh cylinder_mesh(const Vec3f& a, const Vec3f& b, float radius, int segments) {
  UKMD_CHECK(segments >= 3, "[render] a cylinder needs >= 3 segments: " << segments);
  UKMD_CHECK(radius > 0, "[render] cylinder radius must be positive: " << radius);
  const Vec3f axis = b - a;
  UKMD_CHECK(axis.squaredNorm() > 0, "[render] cylinder with equal end points");
  const Vec3f w = axis.normalized();
  const Vec3f u = w.unitOrthogonal(), v = w.cross(u);
  Mesh m;
  m.V.resize(2 * segments + 2, 3);
  m.F.resize(4 * segments, 3);
  for (int i = 0; i < segments; ++i) {
    const float ang = 2.0f * std::numbers::pi_v<float> * static_cast<float>(i) / static_cast<float>(segments);
    const Vec3f r = radius * (std::cos(ang) * u + std::sin(ang) * v);
    m.V.row(i) = (a + r).transpose();
    m.V.row(segments + i) = (b + r).transpose();
  }
  const int ca = 2 * segments, cb = 2 * segments + 1;
  m.V.row(ca) = a.transpose();
  m.V.row(cb) = b.transpose();
  for (int i = 0; i < segments; ++i) {
    const int j = (i + 1) % segments;
    // Outward winding: (u, v, w) is right-handed, so i -> j runs counter-clockwise about w.
    m.F.row(4 * i + 0) << i, j, segments + j;
    m.F.row(4 * i + 1) << i, segments + j, segments + i;
    m.F.row(4 * i + 2) << ca, j, i;
    m.F.row(4 * i + 3) << cb, segments + i, segments + j;
  }
  return m;
}

Mesh arrow_mesh(const Vec3f& a, const Vec3f& b, float radius, int segments) {
  UKMD_CHECK(segments >= 3, "[render] an arrow needs >= 3 segments: " << segments);
  const Vec3f axis = b - a;
  const float len = axis.norm();
  UKMD_CHECK(len > 0, "[render] arrow with equal end points");
  const Vec3f w = axis / len;
  const float head = std::min(4.0f * radius, 0.5f * len);
  const Vec3f neck = b - head * w;
  Mesh shaft = cylinder_mesh(a, neck, radius, segments);
  // The cone: a ring of `segments` vertices at the neck, the tip, and the ring's centre.
  const Vec3f u = w.unitOrthogonal(), v = w.cross(u);
  Mesh cone;
  cone.V.resize(segments + 2, 3);
  cone.F.resize(2 * segments, 3);
  for (int i = 0; i < segments; ++i) {
    const float ang = 2.0f * std::numbers::pi_v<float> * static_cast<float>(i) / static_cast<float>(segments);
    cone.V.row(i) = (neck + 2.5f * radius * (std::cos(ang) * u + std::sin(ang) * v)).transpose();
  }
  cone.V.row(segments) = b.transpose();
  cone.V.row(segments + 1) = neck.transpose();
  for (int i = 0; i < segments; ++i) {
    const int j = (i + 1) % segments;
    cone.F.row(2 * i) << i, j, segments;
    cone.F.row(2 * i + 1) << segments + 1, j, i;
  }
  const std::array<const Mesh*, 2> parts = {&shaft, &cone};
  return merge_meshes(std::span<const Mesh* const>(parts));
}

Mesh articulate(const Mesh& mesh, const Articulation& art, float value) {
  Mesh out = mesh;
  if (art.kind == Articulation::Kind::kTranslation) {
    const Vec3f t = value * art.axis.normalized();
    out.V.rowwise() += t.transpose();
    return out;
  }
  const Mat3f R = Eigen::AngleAxisf(value, art.axis.normalized()).toRotationMatrix();
  for (int64_t i = 0; i < out.V.rows(); ++i) {
    const Vec3f p = out.V.row(i).transpose();
    out.V.row(i) = (R * (p - art.pivot) + art.pivot).transpose();
  }
  return out;
}

SceneMesh axis_arrow(const Articulation& art, const Aabb& bounds) {
  const Vec3f dir = art.axis.normalized();
  Vec3f centre = art.pivot;
  float diag = 1.0f;
  if (!is_empty(bounds)) {
    centre = 0.5f * (bounds.lo + bounds.hi);
    diag = std::max((bounds.hi - bounds.lo).norm(), 1e-6f);
  }
  const bool rot = art.kind == Articulation::Kind::kRotation;
  // Hinge: the point of the axis nearest the centre; slider: the centre itself.
  const Vec3f mid = rot ? Vec3f(art.pivot + (centre - art.pivot).dot(dir) * dir) : centre;
  const float half = 0.6f * diag;
  return {arrow_mesh(mid - half * dir, mid + half * dir, 0.006f * diag),
          rot ? kColorRotationAxis : kColorTranslationAxis};
}

Image render_strip(const EmbreeDevice& device, std::span<const SceneMesh> fixed, std::span<const SceneMesh> moving,
                   const Articulation& art, int frames, const RenderOptions& o) {
  check_options(o);
  UKMD_CHECK(frames >= 1, "[render] a strip needs >= 1 frame: " << frames);
  std::vector<float> values(static_cast<size_t>(frames));
  for (int f = 0; f < frames; ++f)
    values[static_cast<size_t>(f)] =
        frames == 1 ? 0.5f * (art.min + art.max)
                    : art.min + (art.max - art.min) * static_cast<float>(f) / static_cast<float>(frames - 1);

  // Every frame's scene first, so one camera sees all poses. A hinge axis is drawn through its
  // pivot; a slider's pivot carries no information, so its axis goes through the moving part.
  const Aabb rest = union_box(bounds_of(fixed), bounds_of(moving));
  const bool rot = art.kind == Articulation::Kind::kRotation;
  const SceneMesh axis = axis_arrow(art, rot ? rest : bounds_of(moving));
  std::vector<std::vector<SceneMesh>> scenes(static_cast<size_t>(frames));
  std::vector<SceneMesh> everything;
  for (int f = 0; f < frames; ++f) {
    auto& s = scenes[static_cast<size_t>(f)];
    s.assign(fixed.begin(), fixed.end());
    s.push_back(axis);
    for (const SceneMesh& m : moving) {
      s.push_back({articulate(m.mesh, art, values[static_cast<size_t>(f)]), m.color});
      everything.push_back(s.back());
    }
  }
  everything.insert(everything.end(), fixed.begin(), fixed.end());
  everything.push_back(axis);
  const Camera cam = fit_camera(everything, o.width, o.height);
  std::vector<Image> imgs;
  imgs.reserve(scenes.size());
  for (const auto& s : scenes) imgs.push_back(render(device, s, cam, o));
  return hstack(imgs, 0, o.background);
}

Image hstack(std::span<const Image> images, int gap, Color background) {
  UKMD_CHECK(gap >= 0, "[render] negative gap " << gap);
  int w = 0, h = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    w += images[i].width + (i > 0 ? gap : 0);
    h = std::max(h, images[i].height);
  }
  Image out(w, h, background);
  int x = 0;
  for (const Image& im : images) {
    blit(out, im, x, 0);
    x += im.width + gap;
  }
  return out;
}

void draw_text(Image& image, int x, int y, std::string_view text, int scale, Color color) {
  UKMD_CHECK(scale >= 1, "[render] text scale must be >= 1: " << scale);
  const uint8_t px[3] = {to_byte(color.r), to_byte(color.g), to_byte(color.b)};
  for (size_t i = 0; i < text.size(); ++i) {
    const auto& rows = glyph(text[i]);
    const int gx = x + static_cast<int>(i) * kGlyphAdvance * scale;
    for (int r = 0; r < kGlyphH; ++r)
      for (int c = 0; c < kGlyphW; ++c) {
        if (!((rows[static_cast<size_t>(r)] >> (kGlyphW - 1 - c)) & 1)) continue;
        for (int dy = 0; dy < scale; ++dy)
          for (int dx = 0; dx < scale; ++dx) {
            const int X = gx + c * scale + dx, Y = y + r * scale + dy;
            if (X >= 0 && Y >= 0 && X < image.width && Y < image.height) std::memcpy(image.at(X, Y), px, 3);
          }
      }
  }
}

Image contact_sheet(std::span<const Image> images, int columns, std::span<const std::string> labels, int gap,
                    int label_scale, Color background) {
  UKMD_CHECK(columns >= 1, "[render] contact sheet needs >= 1 column: " << columns);
  UKMD_CHECK(gap >= 0, "[render] negative gap " << gap);
  UKMD_CHECK(labels.empty() || labels.size() == images.size(),
             "[render] " << labels.size() << " labels for " << images.size() << " images");
  UKMD_CHECK(label_scale >= 1, "[render] label scale must be >= 1: " << label_scale);
  int cw = 0, ch = 0;
  for (const Image& im : images) {
    cw = std::max(cw, im.width);
    ch = std::max(ch, im.height);
  }
  const int label_h = labels.empty() ? 0 : (kGlyphH + 3) * label_scale;
  const int n = static_cast<int>(images.size());
  const int cols = std::max(1, std::min(columns, n));
  const int rows = (n + cols - 1) / cols;
  Image out(gap + cols * (cw + gap), gap + rows * (ch + label_h + gap), background);
  for (int i = 0; i < n; ++i) {
    const int x = gap + (i % cols) * (cw + gap), y = gap + (i / cols) * (ch + label_h + gap);
    blit(out, images[static_cast<size_t>(i)], x, y);
    if (!labels.empty()) draw_text(out, x, y + ch + label_scale, labels[static_cast<size_t>(i)], label_scale);
  }
  return out;
}

std::vector<uint8_t> encode_png(const Image& image) {
  UKMD_CHECK(image.width > 0 && image.height > 0, "[render] cannot encode an empty image");
  UKMD_CHECK_EQ(image.rgb.size(), 3 * static_cast<size_t>(image.width) * static_cast<size_t>(image.height),
                "[render] image buffer size");
  std::vector<uint8_t> out;
  const int ok = stbi_write_png_to_func(
      [](void* ctx, void* data, int size) {
        auto* v = static_cast<std::vector<uint8_t>*>(ctx);
        const auto* p = static_cast<const uint8_t*>(data);
        v->insert(v->end(), p, p + size);
      },
      &out, image.width, image.height, 3, image.rgb.data(), 3 * image.width);
  if (!ok) throw std::runtime_error("[render] PNG encoding failed");
  return out;
}

void write_png(const std::filesystem::path& path, const Image& image) {
  const std::vector<uint8_t> bytes = encode_png(image);
  write_file_durable(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace ukmd
