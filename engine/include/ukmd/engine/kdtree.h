// KdTree: a nanoflann KD-tree over an existing Points matrix, for nearest, k-nearest and
// radius queries in 3-D. The tree indexes the caller's rows in place (PointsAdaptor: the
// kdtree_get_point_count / kdtree_get_pt / kdtree_get_bbox trio) and never copies them, so
// the Points must outlive the tree and must not be modified or resized while it exists.
// Distances are squared Euclidean (`sq_dist`), as nanoflann's L2_Simple computes them.
// Threading guarantees: construction is single-threaded and not concurrent-safe; all queries
// are const, touch no shared mutable state and may run concurrently from any number of
// threads on one tree (the batch query below does exactly that via parallel_for).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "ukmd/engine/types.h"

namespace ukmd {

// The nanoflann dataset adaptor over #P x 3 row-major points; holds a reference only.
struct PointsAdaptor {
  const Points& pts;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(pts.rows()); }
  float kdtree_get_pt(size_t i, size_t d) const {
    return pts(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }  // let nanoflann compute it
};

struct Neighbor {
  int32_t index = -1;    // row of the indexed Points; -1 when none was found
  float sq_dist = 0.0f;  // squared distance to the query
};

class KdTree {
 public:
  // `X` #X x 3 points, indexed in place (#X may be 0: every query then finds nothing).
  // leaf_size is nanoflann's leaf_max_size.
  explicit KdTree(const Points& X, int leaf_size = 10);
  KdTree(Points&&, int = 10) = delete;  // a temporary would dangle
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;

  int64_t size() const;
  const Points& points() const;

  // Nearest row to `q` (index -1, sq_dist +inf for an empty tree).
  Neighbor nearest(const Vec3f& q) const;
  // min(k, size()) nearest rows, ascending sq_dist.
  std::vector<Neighbor> knn(const Vec3f& q, int k) const;
  // All rows with sq_dist < radius^2 (strict, like nanoflann), ascending sq_dist when sorted.
  // `out` is cleared first; reuse it across calls to avoid allocation.
  void radius(const Vec3f& q, float radius, std::vector<Neighbor>& out, bool sorted = true) const;
  std::vector<Neighbor> radius(const Vec3f& q, float radius, bool sorted = true) const;

  // Batch nearest: `Q` #Q x 3 query points; index and sq_dist resized to #Q. Parallel over Q.
  void nearest(const Points& Q, Eigen::VectorXi& index, Eigen::VectorXf& sq_dist) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ukmd
