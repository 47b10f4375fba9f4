#include "ukmd/engine/sampling.h"

#include <algorithm>
#include <cmath>

#include "ukmd/engine/check.h"

namespace ukmd {

Points sample_surface(const Mesh& mesh, int64_t n, Rng& rng, std::vector<int32_t>* face) {
  UKMD_CHECK(n >= 0, "[sampling] negative sample count " << n);
  const Eigen::VectorXd area = face_areas(mesh);  // also validates F
  // Inclusive prefix sums: triangle f owns [cdf[f-1], cdf[f]); a zero-area triangle owns an
  // empty interval and can never be chosen.
  std::vector<double> cdf(static_cast<size_t>(area.size()));
  double total = 0;
  for (Eigen::Index f = 0; f < area.size(); ++f) cdf[static_cast<size_t>(f)] = (total += area[f]);
  Points out(n, 3);
  if (face) face->resize(static_cast<size_t>(n));
  if (n == 0) return out;
  UKMD_CHECK(total > 0, "[sampling] mesh has zero total surface area (" << mesh.F.rows() << " faces), cannot sample");
  for (int64_t i = 0; i < n; ++i) {
    const double u = rng.uniform() * total;
    auto it = std::upper_bound(cdf.begin(), cdf.end(), u);
    if (it == cdf.end()) --it;                                      // u rounded up to total
    while (it != cdf.begin() && area[it - cdf.begin()] == 0) --it;  // only after that rounding
    const auto f = static_cast<Eigen::Index>(it - cdf.begin());
    const double s = std::sqrt(rng.uniform()), r2 = rng.uniform();
    const Vec3d a = mesh.V.row(mesh.F(f, 0)).cast<double>().transpose();
    const Vec3d b = mesh.V.row(mesh.F(f, 1)).cast<double>().transpose();
    const Vec3d c = mesh.V.row(mesh.F(f, 2)).cast<double>().transpose();
    out.row(i) = ((1 - s) * a + s * (1 - r2) * b + s * r2 * c).cast<float>().transpose();
    if (face) (*face)[static_cast<size_t>(i)] = static_cast<int32_t>(f);
  }
  return out;
}

Points resample_with_replacement(const Points& X, int64_t n, Rng& rng) {
  UKMD_CHECK(n >= 0, "[sampling] negative sample count " << n);
  Points out(n, 3);
  if (n == 0) return out;
  UKMD_CHECK(X.rows() > 0, "[sampling] cannot resample from an empty point set");
  for (int64_t i = 0; i < n; ++i)
    out.row(i) = X.row(static_cast<Eigen::Index>(rng.below(static_cast<uint64_t>(X.rows()))));
  return out;
}

}  // namespace ukmd
