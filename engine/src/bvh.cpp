#include "ukmd/engine/bvh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include <embree3/rtcore.h>

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

namespace ukmd {
namespace {

struct DeviceDeleter {
  void operator()(RTCDeviceTy* d) const { rtcReleaseDevice(d); }
};
struct SceneDeleter {
  void operator()(RTCSceneTy* s) const { rtcReleaseScene(s); }
};
struct GeometryDeleter {
  void operator()(RTCGeometryTy* g) const { rtcReleaseGeometry(g); }
};
using DevicePtr = std::unique_ptr<RTCDeviceTy, DeviceDeleter>;
using ScenePtr = std::unique_ptr<RTCSceneTy, SceneDeleter>;
using GeometryPtr = std::unique_ptr<RTCGeometryTy, GeometryDeleter>;

const char* error_name(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "none";
    case RTC_ERROR_UNKNOWN: return "unknown";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
  }
  return "?";
}

using V3 = Eigen::Vector3d;

// Closest point on segment [a, b] to p (a == b allowed).
V3 closest_on_segment(const V3& p, const V3& a, const V3& b) {
  const V3 ab = b - a;
  const double len2 = ab.squaredNorm();
  if (!(len2 > 0)) return a;
  const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
  return a + t * ab;
}

// Ericson, Real-Time Collision Detection 5.1.5: Voronoi regions of the triangle. The face
// region divides by the squared doubled area, so degenerate triangles use their edges instead.
V3 closest_on_triangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) return a + (d1 / (d1 - d3)) * ab;
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0 && (d4 - d3) + (d5 - d6) > 0)
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = va + vb + vc;
  if (!(denom > 1e-300) || va < 0 || vb < 0 || vc < 0) {
    // Degenerate (or rounding put us in no region): best of the three edges.
    const std::array<V3, 3> cand{closest_on_segment(p, a, b), closest_on_segment(p, b, c),
                                 closest_on_segment(p, c, a)};
    size_t k = 0;
    for (size_t j = 1; j < 3; ++j)
      if ((cand[j] - p).squaredNorm() < (cand[k] - p).squaredNorm()) k = j;
    return cand[k];
  }
  const double v = vb / denom, w = vc / denom;
  return a + ab * v + ac * w;
}

// Squared distance between segments [p1, q1] and [p2, q2] (Ericson 5.1.9; degenerate ok).
double seg_seg_sq(const V3& p1, const V3& q1, const V3& p2, const V3& q2) {
  const V3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0, t = 0;
  if (a <= 0 && e <= 0) return r.squaredNorm();
  if (a <= 0) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= 0) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > 0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p1 + d1 * s) - (p2 + d2 * t)).squaredNorm();
}

// Does segment [p, q] cross triangle (a, b, c)? (Moller-Trumbore; parallel segments report
// no crossing, which is safe: the caller's edge-edge and vertex-face distances cover them.)
bool segment_hits_triangle(const V3& p, const V3& q, const V3& a, const V3& b, const V3& c) {
  const V3 dir = q - p, e1 = b - a, e2 = c - a, h = dir.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-300) return false;
  const double inv = 1.0 / det;
  const V3 s = p - a;
  const double u = inv * s.dot(h);
  if (u < 0 || u > 1) return false;
  const V3 qv = s.cross(e1);
  const double v = inv * dir.dot(qv);
  if (v < 0 || u + v > 1) return false;
  const double t = inv * e2.dot(qv);
  return t >= 0 && t <= 1;
}

// Squared distance between triangles A and B: 0 if they cross, else the least of the six
// vertex-face and nine edge-edge distances (the minimum of two disjoint triangles is always
// attained by one of those pairs).
double tri_tri_sq(const std::array<V3, 3>& A, const std::array<V3, 3>& B) {
  for (int i = 0; i < 3; ++i) {
    if (segment_hits_triangle(A[i], A[(i + 1) % 3], B[0], B[1], B[2])) return 0;
    if (segment_hits_triangle(B[i], B[(i + 1) % 3], A[0], A[1], A[2])) return 0;
  }
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    best = std::min(best, (closest_on_triangle(A[i], B[0], B[1], B[2]) - A[i]).squaredNorm());
    best = std::min(best, (closest_on_triangle(B[i], A[0], A[1], A[2]) - B[i]).squaredNorm());
    for (int j = 0; j < 3; ++j)
      best = std::min(best, seg_seg_sq(A[i], A[(i + 1) % 3], B[j], B[(j + 1) % 3]));
  }
  return best;
}

std::array<V3, 3> triangle(const Mesh& m, int64_t f) {
  return {m.V.row(m.F(f, 0)).cast<double>().transpose(), m.V.row(m.F(f, 1)).cast<double>().transpose(),
          m.V.row(m.F(f, 2)).cast<double>().transpose()};
}

}  // namespace

Vec3f closest_point_on_triangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  return closest_on_triangle(p.cast<double>(), a.cast<double>(), b.cast<double>(), c.cast<double>()).cast<float>();
}

// ---------------------------------------------------------------------------------------------
// EmbreeDevice

struct EmbreeDevice::Impl {
  std::mutex mutex;     // the callback may fire on Embree's worker threads
  std::string errors;   // recorded since the last throw_if_error
  DevicePtr device;
};

EmbreeDevice::EmbreeDevice(const char* config) : impl_(std::make_unique<Impl>()) {
  impl_->device.reset(rtcNewDevice(config ? config : ""));
  if (!impl_->device) {
    throw std::runtime_error(std::string("[embree] rtcNewDevice failed: ") + error_name(rtcGetDeviceError(nullptr)));
  }
  rtcSetDeviceErrorFunction(
      impl_->device.get(),
      [](void* user, RTCError code, const char* str) {
        auto* impl = static_cast<Impl*>(user);
        std::lock_guard<std::mutex> lock(impl->mutex);
        if (!impl->errors.empty()) impl->errors += "; ";
        impl->errors += std::string(error_name(code)) + ": " + (str ? str : "");
      },
      impl_.get());
}

EmbreeDevice::~EmbreeDevice() {
  // Scenes still alive keep the RTCDevice alive: detach the callback from our state first.
  if (impl_ && impl_->device) rtcSetDeviceErrorFunction(impl_->device.get(), nullptr, nullptr);
}
EmbreeDevice::EmbreeDevice(EmbreeDevice&&) noexcept = default;
EmbreeDevice& EmbreeDevice::operator=(EmbreeDevice&& other) noexcept {
  if (this != &other) {
    if (impl_ && impl_->device) rtcSetDeviceErrorFunction(impl_->device.get(), nullptr, nullptr);
    impl_ = std::move(other.impl_);
  }
  return *this;
}

void* EmbreeDevice::handle() const { return impl_->device.get(); }

void EmbreeDevice::throw_if_error(const char* what) const {
  std::string msg;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    msg.swap(impl_->errors);
  }
  const RTCError code = rtcGetDeviceError(impl_->device.get());  // also clears Embree's slot
  if (msg.empty() && code != RTC_ERROR_NONE) msg = error_name(code);
  if (!msg.empty()) throw std::runtime_error(std::string("[embree] ") + what + ": " + msg);
}

// ---------------------------------------------------------------------------------------------
// TriangleBvh

struct TriangleBvh::Impl {
  Mesh mesh;
  ScenePtr scene;
};

TriangleBvh::TriangleBvh(const EmbreeDevice& device, const Mesh& mesh) : impl_(std::make_unique<Impl>()) {
  check_mesh(mesh, "[bvh]");
  UKMD_CHECK(mesh.V.allFinite(), "[bvh] non-finite vertex coordinate");
  impl_->mesh = mesh;
  auto* dev = static_cast<RTCDevice>(device.handle());
  device.throw_if_error("before building a BVH");  // do not blame this build for old errors
  impl_->scene.reset(rtcNewScene(dev));
  device.throw_if_error("rtcNewScene");
  // Robust traversal: rays through shared edges and vertices must not slip through.
  rtcSetSceneFlags(impl_->scene.get(), RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene.get(), RTC_BUILD_QUALITY_HIGH);
  if (mesh.F.rows() > 0) {
    GeometryPtr geom(rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE));
    device.throw_if_error("rtcNewGeometry");
    // Embree-owned buffers: Embree reads 16 bytes per float3 vertex, so ours (12 bytes per
    // row, unpadded) cannot be shared directly.
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), static_cast<size_t>(mesh.V.rows())));
    auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(uint32_t), static_cast<size_t>(mesh.F.rows())));
    device.throw_if_error("rtcSetNewGeometryBuffer");
    std::memcpy(vb, mesh.V.data(), sizeof(float) * 3 * static_cast<size_t>(mesh.V.rows()));
    std::memcpy(ib, mesh.F.data(), sizeof(int32_t) * 3 * static_cast<size_t>(mesh.F.rows()));
    rtcCommitGeometry(geom.get());
    rtcAttachGeometry(impl_->scene.get(), geom.get());  // geomID 0; the scene holds a reference
    device.throw_if_error("attaching the triangle geometry");
  }
  rtcCommitScene(impl_->scene.get());
  device.throw_if_error("rtcCommitScene");
}

TriangleBvh::~TriangleBvh() = default;
TriangleBvh::TriangleBvh(TriangleBvh&&) noexcept = default;
TriangleBvh& TriangleBvh::operator=(TriangleBvh&&) noexcept = default;

const Mesh& TriangleBvh::mesh() const { return impl_->mesh; }

namespace {

struct PointQueryState {
  const Mesh* mesh;
  ClosestPoint best;
};

// Embree calls this for every triangle whose bounds meet the query sphere; a closer triangle
// shrinks the sphere so the traversal prunes harder. Ties keep the lower face index.
bool closest_point_callback(RTCPointQueryFunctionArguments* args) {
  auto* st = static_cast<PointQueryState*>(args->userPtr);
  const auto f = static_cast<int64_t>(args->primID);
  const std::array<V3, 3> t = triangle(*st->mesh, f);
  const V3 q(args->query->x, args->query->y, args->query->z);
  const V3 c = closest_on_triangle(q, t[0], t[1], t[2]);
  const auto sq = static_cast<float>((c - q).squaredNorm());
  if (sq < st->best.sq_dist || (sq == st->best.sq_dist && f < st->best.face)) {
    st->best = {sq, static_cast<int32_t>(f), c.cast<float>()};
    args->query->radius = std::sqrt(sq);
    return true;
  }
  return false;
}

}  // namespace

ClosestPoint TriangleBvh::closest_point(const Vec3f& p, float max_dist) const {
  PointQueryState st{&impl_->mesh, {}};
  st.best.sq_dist = std::isinf(max_dist) ? max_dist : max_dist * max_dist;
  if (impl_->mesh.F.rows() == 0) return st.best;
  RTCPointQuery q;
  q.x = p.x();
  q.y = p.y();
  q.z = p.z();
  q.time = 0.0f;
  q.radius = max_dist;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene.get(), &q, &ctx, closest_point_callback, &st);
  if (st.best.face < 0) st.best.sq_dist = std::numeric_limits<float>::infinity();
  return st.best;
}

void TriangleBvh::closest_points(const Points& P, Eigen::VectorXf& sq_dist, Eigen::VectorXi& face,
                                 Points* closest) const {
  sq_dist.resize(P.rows());
  face.resize(P.rows());
  if (closest) closest->resize(P.rows(), 3);
  parallel_for(0, P.rows(), [&](int64_t i) {
    const ClosestPoint cp = closest_point(P.row(i).transpose());
    sq_dist[i] = cp.sq_dist;
    face[i] = cp.face;
    if (closest) closest->row(i) = cp.point.transpose();
  }, 64);
}

RayHit TriangleBvh::intersect(const Vec3f& origin, const Vec3f& dir, float tnear, float tfar) const {
  RayHit out;
  if (impl_->mesh.F.rows() == 0) return out;
  RTCRayHit rh;
  rh.ray.org_x = origin.x();
  rh.ray.org_y = origin.y();
  rh.ray.org_z = origin.z();
  rh.ray.dir_x = dir.x();
  rh.ray.dir_y = dir.y();
  rh.ray.dir_z = dir.z();
  rh.ray.tnear = tnear;
  rh.ray.tfar = tfar;
  rh.ray.time = 0.0f;
  rh.ray.mask = ~0u;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcIntersect1(impl_->scene.get(), &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return out;
  out.t = rh.ray.tfar;
  out.face = static_cast<int32_t>(rh.hit.primID);
  out.u = rh.hit.u;
  out.v = rh.hit.v;
  out.normal = Vec3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  return out;
}

void TriangleBvh::intersect(const Points& O, const Points& D, std::vector<RayHit>& hits) const {
  UKMD_CHECK_EQ(O.rows(), D.rows(), "[bvh] ray origins and directions differ in count");
  hits.resize(static_cast<size_t>(O.rows()));
  parallel_for(0, O.rows(), [&](int64_t i) {
    hits[static_cast<size_t>(i)] = intersect(O.row(i).transpose(), D.row(i).transpose());
  }, 64);
}

// ---------------------------------------------------------------------------------------------
// mesh_distance

namespace {

struct TriQueryState {
  const Mesh* a;
  const Mesh* b;
  std::array<V3, 3> tri;  // the triangle of a being queried
  double reach;           // its vertices' largest distance from the query centre
  double best_sq;
  int32_t best_face = -1;
};

bool tri_query_callback(RTCPointQueryFunctionArguments* args) {
  auto* st = static_cast<TriQueryState*>(args->userPtr);
  const auto f = static_cast<int64_t>(args->primID);
  const double sq = tri_tri_sq(st->tri, triangle(*st->b, f));
  if (sq < st->best_sq || (sq == st->best_sq && st->best_face >= 0 && f < st->best_face)) {
    st->best_sq = sq;
    st->best_face = static_cast<int32_t>(f);
    // Any triangle closer than best has a point within sqrt(best) of tri, hence within
    // sqrt(best) + reach of the centre: the sphere stays conservative.
    args->query->radius = static_cast<float>(std::sqrt(sq) + st->reach) * (1 + 1e-6f);
    return true;
  }
  return false;
}

}  // namespace

MeshDistance mesh_distance(const TriangleBvh& a, const TriangleBvh& b) {
  const Mesh& A = a.mesh();
  const Mesh& B = b.mesh();
  MeshDistance out;
  if (A.F.rows() == 0 || B.F.rows() == 0) return out;

  // Upper bound from a's vertices (all on a's surface): most of a's triangles are then pruned
  // at the root of b's BVH.
  std::vector<int32_t> vert_face(static_cast<size_t>(A.V.rows()), -1);  // a face using the vertex
  for (Eigen::Index f = A.F.rows(); f-- > 0;)
    for (int k = 0; k < 3; ++k) vert_face[static_cast<size_t>(A.F(f, k))] = static_cast<int32_t>(f);
  std::vector<ClosestPoint> vq(static_cast<size_t>(A.V.rows()));
  parallel_for(0, A.V.rows(), [&](int64_t v) {
    if (vert_face[static_cast<size_t>(v)] >= 0) vq[static_cast<size_t>(v)] = b.closest_point(A.V.row(v).transpose());
  }, 64);
  double bound = std::numeric_limits<double>::infinity();
  for (size_t v = 0; v < vq.size(); ++v)
    if (vert_face[v] >= 0 && vq[v].sq_dist < bound) {
      // Exact double distance for the bound (the float one may round below the true value).
      const std::array<V3, 3> t = triangle(B, vq[v].face);
      const V3 p = A.V.row(static_cast<Eigen::Index>(v)).cast<double>().transpose();
      const double sq = (closest_on_triangle(p, t[0], t[1], t[2]) - p).squaredNorm();
      if (sq < bound) {
        bound = sq;
        out.face_a = vert_face[v];
        out.face_b = vq[v].face;
      }
    }

  // Per triangle of a: b's triangles that may beat the bound. One slot per triangle.
  std::vector<double> tri_sq(static_cast<size_t>(A.F.rows()), std::numeric_limits<double>::infinity());
  std::vector<int32_t> tri_face(static_cast<size_t>(A.F.rows()), -1);
  parallel_for(0, A.F.rows(), [&](int64_t f) {
    TriQueryState st{&A, &B, triangle(A, f), 0.0, bound};
    const V3 centre = (st.tri[0] + st.tri[1] + st.tri[2]) / 3;
    for (const V3& p : st.tri) st.reach = std::max(st.reach, (p - centre).norm());
    RTCPointQuery q;
    q.x = static_cast<float>(centre.x());
    q.y = static_cast<float>(centre.y());
    q.z = static_cast<float>(centre.z());
    q.time = 0.0f;
    // Slightly inflated so float rounding of the centre cannot cull a qualifying triangle.
    q.radius = static_cast<float>(std::sqrt(bound) + st.reach) * (1 + 1e-6f) + 1e-30f;
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    rtcPointQuery(b.impl_->scene.get(), &q, &ctx, tri_query_callback, &st);
    tri_sq[static_cast<size_t>(f)] = st.best_sq;
    tri_face[static_cast<size_t>(f)] = st.best_face;
  }, 16);
  double best = bound;
  for (size_t f = 0; f < tri_sq.size(); ++f)
    if (tri_face[f] >= 0 && tri_sq[f] < best) {
      best = tri_sq[f];
      out.face_a = static_cast<int32_t>(f);
      out.face_b = tri_face[f];
    }
  out.sq_dist = static_cast<float>(best);
  return out;
}

}  // namespace ukmd
