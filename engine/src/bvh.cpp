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
#include "ukmd/engine/triangle_distance.h"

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
    case RTC_ERROR_NONE:
      return "none";
    case RTC_ERROR_UNKNOWN:
      return "unknown";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
  }
  return "?";
}

using V3 = Eigen::Vector3d;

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
  std::mutex mutex;    // the callback may fire on Embree's worker threads
  std::string errors;  // recorded since the last throw_if_error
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
    auto* ib =
        static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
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
  parallel_for(
      0, P.rows(),
      [&](int64_t i) {
        const ClosestPoint cp = closest_point(P.row(i).transpose());
        sq_dist[i] = cp.sq_dist;
        face[i] = cp.face;
        if (closest) closest->row(i) = cp.point.transpose();
      },
      64);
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
  parallel_for(
      0, O.rows(),
      [&](int64_t i) { hits[static_cast<size_t>(i)] = intersect(O.row(i).transpose(), D.row(i).transpose()); }, 64);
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
  const double sq = triangle_triangle_sq_dist(st->tri, triangle(*st->b, f));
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
  parallel_for(
      0, A.V.rows(),
      [&](int64_t v) {
        if (vert_face[static_cast<size_t>(v)] >= 0)
          vq[static_cast<size_t>(v)] = b.closest_point(A.V.row(v).transpose());
      },
      64);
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
  parallel_for(
      0, A.F.rows(),
      [&](int64_t f) {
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
      },
      16);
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
