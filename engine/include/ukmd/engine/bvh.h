// Embree 3 BVHs over triangle meshes: closest-point queries, mesh-to-mesh distance and ray
// casting. Embree handles are held by RAII wrappers (unique_ptr with rtcRelease* deleters).
//   EmbreeDevice  one per program, created by the tool and passed in explicitly (no globals).
//                 Its error callback records the first Embree error; every wrapper call that
//                 talks to Embree checks it and throws std::runtime_error("[embree] ...").
//   TriangleBvh   a committed scene holding one triangle mesh (its own copy of V and F, since
//                 Embree needs padded buffers and the exact closest-point code reads them).
// Threading guarantees: building a TriangleBvh is not concurrent-safe on one object (Embree
// may use its own threads internally); every query is const and may run concurrently from
// any number of threads (the batch queries use parallel_for).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>

#include <Eigen/Core>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"

namespace ukmd {

class EmbreeDevice {
 public:
  // `config` is Embree's device configuration string (e.g. "threads=1"); empty for default.
  explicit EmbreeDevice(const char* config = "");
  ~EmbreeDevice();
  EmbreeDevice(EmbreeDevice&&) noexcept;
  EmbreeDevice& operator=(EmbreeDevice&&) noexcept;

  void* handle() const;  // the RTCDevice (void* so this header need not include Embree)
  // Throws std::runtime_error with the recorded error message(s) if Embree reported any since
  // the last call, clearing them. `what` names the operation for the message.
  void throw_if_error(const char* what) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Closest point on a mesh surface.
struct ClosestPoint {
  float sq_dist = std::numeric_limits<float>::infinity();  // squared distance to the query
  int32_t face = -1;                                       // triangle index; -1 if none
  Vec3f point = Vec3f::Zero();                             // the closest surface point
};

// Nearest ray hit.
struct RayHit {
  float t = std::numeric_limits<float>::infinity();  // ray parameter: origin + t dir
  int32_t face = -1;                                 // triangle index; -1 on a miss
  float u = 0, v = 0;                                // Embree barycentrics: p = (1-u-v)a + ub + vc
  Vec3f normal = Vec3f::Zero();                      // unnormalised geometric normal (b-a)x(c-a)
  bool hit() const { return face >= 0; }
};

// Closest pair between two meshes.
struct MeshDistance {
  float sq_dist = std::numeric_limits<float>::infinity();  // squared minimum distance
  int32_t face_a = -1, face_b = -1;                        // the triangles attaining it
};

class TriangleBvh {
 public:
  // `mesh` triangles (copied). An empty mesh is allowed: queries then find nothing.
  // `device` must outlive the BVH (its error state is checked while building).
  TriangleBvh(const EmbreeDevice& device, const Mesh& mesh);
  ~TriangleBvh();
  TriangleBvh(TriangleBvh&&) noexcept;
  TriangleBvh& operator=(TriangleBvh&&) noexcept;

  const Mesh& mesh() const;

  // Closest surface point to `p` (world frame) within `max_dist` (face -1 when none).
  ClosestPoint closest_point(const Vec3f& p, float max_dist = std::numeric_limits<float>::infinity()) const;
  // Batch: `P` #P x 3 query points; sq_dist, face resized to #P and, when not null, `closest`
  // to #P x 3. Parallel over P.
  void closest_points(const Points& P, Eigen::VectorXf& sq_dist, Eigen::VectorXi& face,
                      Points* closest = nullptr) const;

  // First hit of origin + t dir for t in [tnear, tfar] (dir need not be unit).
  RayHit intersect(const Vec3f& origin, const Vec3f& dir, float tnear = 0.0f,
                   float tfar = std::numeric_limits<float>::infinity()) const;
  // Batch: `O`, `D` #R x 3 origins and directions; `hits` resized to #R. Parallel over rays.
  void intersect(const Points& O, const Points& D, std::vector<RayHit>& hits) const;

 private:
  friend MeshDistance mesh_distance(const TriangleBvh& a, const TriangleBvh& b);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Exact minimum distance between the surfaces of two meshes (0 when they touch or cross):
// the minimum over triangle pairs of the triangle-triangle distance, pruned with `b`'s BVH.
// Parallel over a's triangles; the result does not depend on the thread count.
MeshDistance mesh_distance(const TriangleBvh& a, const TriangleBvh& b);

// Exact closest point on triangle (a, b, c) to p (handles degenerate triangles).
Vec3f closest_point_on_triangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c);

}  // namespace ukmd
