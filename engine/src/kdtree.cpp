#include "ukmd/engine/kdtree.h"

#include <algorithm>
#include <limits>

#include <nanoflann.hpp>

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

namespace ukmd {

using NanoIndex =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointsAdaptor>, PointsAdaptor, 3, uint32_t>;

struct KdTree::Impl {
  PointsAdaptor adaptor;
  NanoIndex index;
  Impl(const Points& X, int leaf_size)
      : adaptor{X}, index(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<size_t>(leaf_size))) {}
};

KdTree::KdTree(const Points& X, int leaf_size) {
  UKMD_CHECK(leaf_size >= 1, "[kdtree] leaf_size must be >= 1, got " << leaf_size);
  UKMD_CHECK(X.rows() <= std::numeric_limits<int32_t>::max(), "[kdtree] too many points: " << X.rows());
  impl_ = std::make_unique<Impl>(X, leaf_size);  // builds the index
}
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

int64_t KdTree::size() const { return impl_->adaptor.pts.rows(); }
const Points& KdTree::points() const { return impl_->adaptor.pts; }

Neighbor KdTree::nearest(const Vec3f& q) const {
  uint32_t idx = 0;
  float sq = std::numeric_limits<float>::infinity();
  nanoflann::KNNResultSet<float, uint32_t> rs(1);
  rs.init(&idx, &sq);
  impl_->index.findNeighbors(rs, q.data(), nanoflann::SearchParams());
  if (rs.size() == 0) return {-1, std::numeric_limits<float>::infinity()};
  return {static_cast<int32_t>(idx), sq};
}

std::vector<Neighbor> KdTree::knn(const Vec3f& q, int k) const {
  UKMD_CHECK(k >= 0, "[kdtree] negative k " << k);
  const size_t kk = std::min<size_t>(static_cast<size_t>(k), static_cast<size_t>(size()));
  std::vector<Neighbor> out;
  if (kk == 0) return out;
  std::vector<uint32_t> idx(kk);
  std::vector<float> sq(kk);
  const size_t found = impl_->index.knnSearch(q.data(), kk, idx.data(), sq.data());
  out.resize(found);
  for (size_t i = 0; i < found; ++i) out[i] = {static_cast<int32_t>(idx[i]), sq[i]};
  return out;
}

namespace {
// nanoflann result-set concept writing straight into the caller's vector (no scratch copy).
struct NeighborRadiusSet {
  float sq_radius;
  std::vector<Neighbor>& out;
  void init() { out.clear(); }
  void clear() { out.clear(); }
  size_t size() const { return out.size(); }
  bool full() const { return true; }
  bool addPoint(float sq_dist, uint32_t index) {
    if (sq_dist < sq_radius) out.push_back({static_cast<int32_t>(index), sq_dist});
    return true;
  }
  float worstDist() const { return sq_radius; }
};
}  // namespace

void KdTree::radius(const Vec3f& q, float r, std::vector<Neighbor>& out, bool sorted) const {
  UKMD_CHECK(r >= 0, "[kdtree] negative radius " << r);
  out.clear();
  if (size() == 0) return;
  NeighborRadiusSet rs{r * r, out};  // nanoflann's L2 radius is squared
  impl_->index.radiusSearchCustomCallback(q.data(), rs, nanoflann::SearchParams());
  if (sorted)  // ties by index, so the order is fully determined
    std::sort(out.begin(), out.end(), [](const Neighbor& a, const Neighbor& b) {
      return a.sq_dist < b.sq_dist || (a.sq_dist == b.sq_dist && a.index < b.index);
    });
}

std::vector<Neighbor> KdTree::radius(const Vec3f& q, float r, bool sorted) const {
  std::vector<Neighbor> out;
  radius(q, r, out, sorted);
  return out;
}

void KdTree::nearest(const Points& Q, Eigen::VectorXi& index, Eigen::VectorXf& sq_dist) const {
  index.resize(Q.rows());
  sq_dist.resize(Q.rows());
  parallel_for(
      0, Q.rows(),
      [&](int64_t i) {
        const Neighbor nb = nearest(Q.row(i).transpose());
        index[i] = nb.index;
        sq_dist[i] = nb.sq_dist;
      },
      256);
}

}  // namespace ukmd
