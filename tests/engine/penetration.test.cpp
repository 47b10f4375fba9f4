// GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsics where Eigen's packets
// are inlined here (GCC bug 105593, as in pipeline/src/motion/motion_loss.cpp); silenced before
// immintrin.h is first read.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include "ukmd/engine/penetration.h"

#include <doctest/doctest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <vector>

#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"

namespace {

using ukmd::BoxMotion;
using ukmd::MotionGrad;
using ukmd::MotionType;
using ukmd::OrientedBox;
using ukmd::SweepOptions;
using Vec3 = ukmd::Vec3T<double>;
using Mat3 = ukmd::Mat3T<double>;
using PD = ukmd::PointsT<double>;

Mat3 random_rotation(ukmd::Rng& rng) {
  Vec3 a{rng.normal(), rng.normal(), rng.normal()};
  return ukmd::rodrigues<double>(a, rng.uniform(-3, 3));
}

// The definition, with the box moved explicitly (independent of the u = A x + b algebra).
OrientedBox<double> moved_box(const OrientedBox<double>& b, const BoxMotion<double>& m, double t) {
  const Vec3 u = m.axis.normalized();
  if (m.type == MotionType::kTranslation) return {b.R, b.c + t * m.amount * u, b.z};
  const Mat3 K = ukmd::rodrigues<double>(m.axis, t * m.amount);
  return {K * b.R, K * (b.c - m.pivot) + m.pivot, b.z};
}

double oracle_collision(const PD& X, const OrientedBox<double>& b, const BoxMotion<double>& m,
                        const SweepOptions<double>& o) {
  double s = 0;
  for (double t : o.fractions) {
    const auto bt = moved_box(b, m, t);
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      const Vec3 e = bt.z - (bt.R.transpose() * (X.row(i).transpose() - bt.c)).cwiseAbs();
      const double pen = e.minCoeff() >= o.pen_threshold ? e.minCoeff() : 0.0;
      s += pen * pen;
    }
  }
  return s / double(o.fractions.size()) / o.path_divisor;
}

struct Problem {
  PD X;
  OrientedBox<double> box;
  BoxMotion<double> motion;
};

Problem random_problem(ukmd::Rng& rng, MotionType type, int n) {
  Problem p;
  p.box.R = random_rotation(rng);
  p.box.c = Vec3{rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)};
  p.box.z = Vec3{rng.uniform(0.2, 0.5), rng.uniform(0.2, 0.5), rng.uniform(0.2, 0.5)};
  p.motion.type = type;
  p.motion.axis = Vec3{rng.normal(), rng.normal(), rng.normal()};
  p.motion.pivot = p.box.c + Vec3{rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)};
  p.motion.amount = type == MotionType::kRotation ? rng.uniform(0.3, 1.5) : rng.uniform(0.1, 0.4);
  p.X.resize(n, 3);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) p.X(i, d) = rng.uniform(-0.7, 0.7);
  return p;
}

// All differentiable inputs as one vector: axis, pivot, amount, centre, extents, then X.
std::vector<double> pack(const Problem& p) {
  std::vector<double> v;
  for (int d = 0; d < 3; ++d) v.push_back(p.motion.axis(d));
  for (int d = 0; d < 3; ++d) v.push_back(p.motion.pivot(d));
  v.push_back(p.motion.amount);
  for (int d = 0; d < 3; ++d) v.push_back(p.box.c(d));
  for (int d = 0; d < 3; ++d) v.push_back(p.box.z(d));
  for (Eigen::Index i = 0; i < p.X.rows(); ++i)
    for (int d = 0; d < 3; ++d) v.push_back(p.X(i, d));
  return v;
}
Problem unpack(const Problem& base, const std::vector<double>& v) {
  Problem p = base;
  size_t k = 0;
  for (int d = 0; d < 3; ++d) p.motion.axis(d) = v[k++];
  for (int d = 0; d < 3; ++d) p.motion.pivot(d) = v[k++];
  p.motion.amount = v[k++];
  for (int d = 0; d < 3; ++d) p.box.c(d) = v[k++];
  for (int d = 0; d < 3; ++d) p.box.z(d) = v[k++];
  for (Eigen::Index i = 0; i < p.X.rows(); ++i)
    for (int d = 0; d < 3; ++d) p.X(i, d) = v[k++];
  return p;
}
std::vector<double> pack_grad(const MotionGrad<double>& g, const PD& dX) {
  std::vector<double> v;
  for (int d = 0; d < 3; ++d) v.push_back(g.axis(d));
  for (int d = 0; d < 3; ++d) v.push_back(g.pivot(d));
  v.push_back(g.amount);
  for (int d = 0; d < 3; ++d) v.push_back(g.centre(d));
  for (int d = 0; d < 3; ++d) v.push_back(g.extents(d));
  for (Eigen::Index i = 0; i < dX.rows(); ++i)
    for (int d = 0; d < 3; ++d) v.push_back(dX(i, d));
  return v;
}

// Central differences of f at every packed coordinate; max abs error relative to max |grad|.
double fd_error(const Problem& base, const std::vector<double>& analytic,
                const std::function<double(const Problem&)>& f, double h = 1e-6) {
  const std::vector<double> x = pack(base);
  double err = 0, scale = 1e-12;
  for (size_t k = 0; k < x.size(); ++k) {
    std::vector<double> xp = x, xm = x;
    xp[k] += h, xm[k] -= h;
    const double fd = (f(unpack(base, xp)) - f(unpack(base, xm))) / (2 * h);
    err = std::max(err, std::abs(fd - analytic[k]));
    scale = std::max(scale, std::abs(fd));
  }
  return err / scale;
}

}  // namespace

TEST_CASE("box pieces: closed forms for a point and the unit box") {
  const OrientedBox<double> unit(Mat3::Identity(), Vec3::Zero(), Vec3::Ones());
  CHECK(ukmd::inside_depth<double>(Vec3(0.5, 0, 0), unit.z) == doctest::Approx(0.5));
  CHECK(ukmd::inside_depth<double>(Vec3(0, 0, 0), unit.z) == doctest::Approx(1.0));
  CHECK(ukmd::inside_depth<double>(Vec3(2, 0, 0), unit.z) == 0.0);
  CHECK(ukmd::outside_sq_dist<double>(Vec3(2, 0, 0), unit.z) == doctest::Approx(1.0));
  CHECK(ukmd::outside_sq_dist<double>(Vec3(2, -3, 0), unit.z) == doctest::Approx(5.0));
  CHECK(ukmd::outside_sq_dist<double>(Vec3(0.3, 0.2, -0.9), unit.z) == 0.0);
  // a rotated, shifted box: the point (c + 2 * axis0) is 1 outside along axis 0
  ukmd::Rng rng(1);
  const Mat3 R = random_rotation(rng);
  const OrientedBox<double> b(R, Vec3(1, 2, 3), Vec3::Ones());
  PD X(2, 3);
  X.row(0) = (b.c + 2 * R.col(0)).transpose();
  X.row(1) = (b.c + 0.25 * R.col(2)).transpose();
  std::vector<double> in(2), out(2);
  ukmd::box_distances<double>(X, b, in, out);
  CHECK(out[0] == doctest::Approx(1.0));
  CHECK(in[0] == 0.0);
  CHECK(in[1] == doctest::Approx(0.75));
  CHECK(out[1] == 0.0);
  Vec3 dp = Vec3::Zero(), dc = Vec3::Zero(), dz = Vec3::Zero();
  CHECK(ukmd::point_outside_sq_dist<double>(X.row(0).transpose(), b, &dp, &dc, &dz) == doctest::Approx(1.0));
  CHECK((dp - 2 * R.col(0)).norm() < 1e-12);  // d/dp |p - face|^2 = 2 (p - face)
  CHECK((dc + dp).norm() < 1e-12);
  CHECK(dz(0) == doctest::Approx(-2.0));
}

TEST_CASE("swept collision: closed forms, the 0.001 jump, and a moved-box oracle") {
  SweepOptions<double> o;
  const OrientedBox<double> unit(Mat3::Identity(), Vec3::Zero(), Vec3::Ones());
  BoxMotion<double> still;
  still.type = MotionType::kTranslation;
  still.amount = 0;
  PD X(1, 3);
  X << 0, 0, 0;  // depth 1 at every step: (1/10) * mean(1) = 0.1
  CHECK(ukmd::swept_collision(X, unit, still, o) == doctest::Approx(0.1));
  X << 0.9995, 0, 0;  // depth 0.0005 < 0.001: the reference's mask gives 0
  CHECK(ukmd::swept_collision(X, unit, still, o) == 0.0);
  X << 0.998, 0, 0;  // depth 0.002 counts
  CHECK(ukmd::swept_collision(X, unit, still, o) == doctest::Approx(0.1 * 0.002 * 0.002));
  // slide the unit box by 2 along x: the origin is inside only for t <= 0.5 (depth 1 - 2t)
  BoxMotion<double> slide;
  slide.type = MotionType::kTranslation;
  slide.axis = Vec3(3, 0, 0);  // not unit on purpose
  slide.amount = 2;
  X << 0, 0, 0;
  double expect = 0;
  for (double t : o.fractions) expect += (1 - 2 * t >= 0.001) ? (1 - 2 * t) * (1 - 2 * t) : 0;
  CHECK(ukmd::swept_collision(X, unit, slide, o) == doctest::Approx(expect / 9 / 10));

  ukmd::Rng rng(2);
  for (MotionType type : {MotionType::kRotation, MotionType::kTranslation}) {
    const Problem p = random_problem(rng, type, 200);
    CHECK(ukmd::swept_collision(p.X, p.box, p.motion, o) ==
          doctest::Approx(oracle_collision(p.X, p.box, p.motion, o)).epsilon(1e-12));
    // float agrees with double
    const ukmd::PointsT<float> Xf = p.X.cast<float>();
    const OrientedBox<float> bf(p.box.R.cast<float>(), p.box.c.cast<float>(), p.box.z.cast<float>());
    BoxMotion<float> mf{p.motion.type, p.motion.axis.cast<float>(), p.motion.pivot.cast<float>(),
                        float(p.motion.amount)};
    CHECK(ukmd::swept_collision(Xf, bf, mf, SweepOptions<float>{}) ==
          doctest::Approx(ukmd::swept_collision(p.X, p.box, p.motion, o)).epsilon(1e-4));
  }
}

TEST_CASE("swept collision gradients match central differences in double") {
  ukmd::Rng rng(3);
  const SweepOptions<double> o;
  for (MotionType type : {MotionType::kRotation, MotionType::kTranslation}) {
    const Problem p = random_problem(rng, type, 40);
    MotionGrad<double> g;
    PD dX = PD::Zero(p.X.rows(), 3);
    const double v = ukmd::swept_collision(p.X, p.box, p.motion, o, &g, &dX, 1.0);
    CHECK(v > 0);
    auto f = [&](const Problem& q) { return ukmd::swept_collision(q.X, q.box, q.motion, o); };
    CAPTURE(static_cast<int>(type));
    CHECK(fd_error(p, pack_grad(g, dX), f) < 1e-6);
    if (type == MotionType::kTranslation) CHECK(g.pivot.norm() == 0.0);
  }
}

TEST_CASE("swept box detachment (mean of the 50 smallest out^2) and gradients") {
  ukmd::Rng rng(4);
  const SweepOptions<double> o;
  for (MotionType type : {MotionType::kTranslation, MotionType::kRotation}) {
    Problem p = random_problem(rng, type, 120);
    p.X *= 2.0;  // most points outside
    // forward against the moved-box definition
    double expect = 0;
    for (double t : o.fractions) {
      const auto bt = moved_box(p.box, p.motion, t);
      std::vector<double> out(size_t(p.X.rows()));
      ukmd::box_distances<double>(p.X, bt, {}, out);
      std::sort(out.begin(), out.end());
      double s = 0;
      for (int i = 0; i < 50; ++i) s += out[size_t(i)];
      expect += s / 50;
    }
    MotionGrad<double> g;
    PD dX = PD::Zero(p.X.rows(), 3);
    CHECK(ukmd::swept_box_detach(p.X, p.box, p.motion, o, &g, &dX) == doctest::Approx(expect / 9 / 10).epsilon(1e-12));
    auto f = [&](const Problem& q) { return ukmd::swept_box_detach(q.X, q.box, q.motion, o); };
    CAPTURE(static_cast<int>(type));
    CHECK(fd_error(p, pack_grad(g, dX), f) < 1e-6);
  }
}

TEST_CASE("swept contact detachment (hinge) and gradients") {
  ukmd::Rng rng(5);
  SweepOptions<double> o;
  Problem p = random_problem(rng, MotionType::kRotation, 30);
  PD Cb(25, 3);
  for (int i = 0; i < 25; ++i)
    for (int d = 0; d < 3; ++d) Cb(i, d) = rng.uniform(-0.7, 0.7) + 0.3;
  MotionGrad<double> g;
  PD dCm = PD::Zero(30, 3), dCb = PD::Zero(25, 3);
  const double v = ukmd::swept_contact_detach(p.X, Cb, p.motion, o, &g, &dCm, &dCb);
  CHECK(v > 0);
  // value against the definition
  double expect = 0;
  for (double t : o.fractions) {
    const Mat3 K = ukmd::rodrigues<double>(p.motion.axis, t * p.motion.amount);
    std::vector<double> d;
    for (int i = 0; i < 30; ++i) {
      const Vec3 m = K * (p.X.row(i).transpose() - p.motion.pivot) + p.motion.pivot;
      double best = 1e30;
      for (int j = 0; j < 25; ++j) best = std::min(best, (m - Cb.row(j).transpose()).norm());
      d.push_back(best);
    }
    std::sort(d.begin(), d.end());
    double s = 0;
    for (int i = 0; i < 10; ++i) s += d[size_t(i)];
    expect += std::max(0.0, s - 0.1);
  }
  CHECK(v == doctest::Approx(expect / 9 / 10).epsilon(1e-12));
  // gradients: the packed "extents/centre" slots are unused here (box-free), so check those
  // of axis, pivot, amount and Cm through the packed layout, and Cb directly
  auto f = [&](const Problem& q) { return ukmd::swept_contact_detach(q.X, Cb, q.motion, o); };
  CHECK(fd_error(p, pack_grad(g, dCm), f) < 1e-6);
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    const int i = int(rng.below(25)), d = int(rng.below(3));
    PD Cp = Cb, Cm2 = Cb;
    Cp(i, d) += h, Cm2(i, d) -= h;
    const double fd =
        (ukmd::swept_contact_detach(p.X, Cp, p.motion, o) - ukmd::swept_contact_detach(p.X, Cm2, p.motion, o)) /
        (2 * h);
    CHECK(dCb(i, d) == doctest::Approx(fd).epsilon(1e-6).scale(1e-3));
  }
}

TEST_CASE("mean of the k smallest: ties toward the lower index, k > n, backward") {
  const std::vector<double> v = {3, 1, 2, 1, 5, 1};
  std::vector<int32_t> sel;
  CHECK(ukmd::mean_k_smallest<double>(v, 2, &sel) == doctest::Approx(1.0));
  CHECK(sel == std::vector<int32_t>{1, 3});
  CHECK(ukmd::mean_k_smallest<double>(v, 4, &sel) == doctest::Approx(5.0 / 4));
  CHECK(sel == std::vector<int32_t>{1, 3, 5, 2});
  CHECK(ukmd::mean_k_smallest<double>(v, 50, &sel) == doctest::Approx(13.0 / 6));
  CHECK(sel.size() == 6);
  std::vector<double> dv(6, 0.0);
  ukmd::mean_k_smallest<double>(v, 3, &sel);
  ukmd::mean_k_smallest_backward<double>(sel, 3.0, dv);
  CHECK(dv == std::vector<double>{0, 1, 0, 1, 0, 1});
  CHECK_THROWS_AS(ukmd::mean_k_smallest<double>(std::vector<double>{}, 1), std::invalid_argument);
}

TEST_CASE("mean of the k smallest equals a full sort by (value, index), with many ties, and a NaN") {
  ukmd::Rng rng(37);
  ukmd::KSmallestWork<float> work;  // one scratch across every size: reuse changes nothing
  for (int n : {1, 7, 50, 51, 400}) {
    std::vector<float> v(static_cast<size_t>(n));
    for (float& x : v) x = float(int(rng.uniform(0, 6)));  // few distinct values: ties everywhere
    for (int64_t k : {int64_t{1}, int64_t{10}, int64_t{50}, int64_t{n}}) {
      std::vector<int32_t> order(static_cast<size_t>(n));
      std::iota(order.begin(), order.end(), 0);
      std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
        return v[size_t(a)] < v[size_t(b)] || (v[size_t(a)] == v[size_t(b)] && a < b);
      });
      order.resize(size_t(std::min<int64_t>(k, n)));
      float sum = 0;
      for (int32_t i : order) sum += v[size_t(i)];
      std::vector<int32_t> sel;
      CAPTURE(n);
      CAPTURE(k);
      CHECK(ukmd::mean_k_smallest<float>(v, k, &sel) == sum / float(order.size()));
      CHECK(sel == order);
      // a bound changes nothing but the speed: too small, exact, loose, none, last call's
      for (float b : {-1.0f, 0.0f, 2.0f, 5.0f, 100.0f, std::numeric_limits<float>::infinity()}) {
        CAPTURE(b);
        float bound = b;
        std::vector<int32_t> sb;
        CHECK(ukmd::mean_k_smallest<float>(v, k, &sb, &bound) == sum / float(order.size()));
        CHECK(sb == order);
        CHECK(ukmd::mean_k_smallest<float>(v, k, &sb, &bound, &work) == sum / float(order.size()));
        CHECK(sb == order);
      }
    }
  }
  std::vector<float> w = {2, std::numeric_limits<float>::quiet_NaN(), 1, 3, 0};
  std::vector<int32_t> sel;
  ukmd::mean_k_smallest<float>(w, 2, &sel);
  CHECK(sel.size() == 2);
  ukmd::mean_k_smallest<float>(w, 2, &sel, nullptr, &work);
  CHECK(sel.size() == 2);
}

TEST_CASE("swept collision batch equals per-joint calls, for 1 and 2 threads") {
  ukmd::Rng rng(6);
  const int nj = 5;
  std::vector<OrientedBox<float>> boxes;
  std::vector<BoxMotion<float>> motions;
  std::vector<int64_t> off = {0};
  std::vector<ukmd::PointsT<float>> clouds;
  for (int j = 0; j < nj; ++j) {
    const Problem p = random_problem(rng, j % 2 ? MotionType::kTranslation : MotionType::kRotation, 50 + 10 * j);
    clouds.push_back(p.X.cast<float>());
    boxes.emplace_back(p.box.R.cast<float>(), p.box.c.cast<float>(), p.box.z.cast<float>());
    motions.push_back(
        {p.motion.type, p.motion.axis.cast<float>(), p.motion.pivot.cast<float>(), float(p.motion.amount)});
    off.push_back(off.back() + p.X.rows());
  }
  ukmd::Points X(off.back(), 3);
  for (int j = 0; j < nj; ++j) X.middleRows(off[size_t(j)], clouds[size_t(j)].rows()) = clouds[size_t(j)];
  const SweepOptions<float> o;
  const int saved = ukmd::num_threads();
  std::vector<std::vector<float>> vals(2, std::vector<float>(nj));
  std::vector<std::vector<MotionGrad<float>>> grads(2, std::vector<MotionGrad<float>>(nj));
  std::vector<ukmd::Points> dXs(2, ukmd::Points::Zero(X.rows(), 3));
  for (int t = 1; t <= 2; ++t) {
    ukmd::set_num_threads(t);
    ukmd::swept_collision_batch(X, off, boxes, motions, o, vals[size_t(t - 1)], grads[size_t(t - 1)],
                                &dXs[size_t(t - 1)]);
  }
  ukmd::set_num_threads(saved);
  CHECK(vals[0] == vals[1]);
  CHECK(dXs[0] == dXs[1]);
  for (int j = 0; j < nj; ++j) {
    MotionGrad<float> g;
    ukmd::PointsT<float> dX = ukmd::PointsT<float>::Zero(clouds[size_t(j)].rows(), 3);
    CHECK(ukmd::swept_collision(clouds[size_t(j)], boxes[size_t(j)], motions[size_t(j)], o, &g, &dX) ==
          vals[1][size_t(j)]);
    CHECK(g.axis == grads[1][size_t(j)].axis);
    CHECK(g.amount == grads[1][size_t(j)].amount);
    CHECK(dX == dXs[1].middleRows(off[size_t(j)], dX.rows()));
  }
}

TEST_CASE("box_penetration (one pose, u = A x + b): a plain twin, the threshold, central differences") {
  ukmd::Rng rng(31);
  const int n = 200;
  std::vector<double> xs(n), ys(n), zs(n);
  for (int i = 0; i < n; ++i)
    xs[size_t(i)] = rng.uniform(-1, 1), ys[size_t(i)] = rng.uniform(-1, 1), zs[size_t(i)] = rng.uniform(-1, 1);
  Mat3 A = random_rotation(rng);
  A(0, 1) += 0.2;  // any affine map, not only a rotation
  const Vec3 b(0.1, -0.05, 0.2), z(0.6, 0.45, 0.7);
  const double thr = 0.001;
  // the twin: per point, every margin z_a - |u_a| at least thr, else 0; depth the smallest
  const auto twin = [&](const Mat3& a, const Vec3& t, const Vec3& ext) {
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      const Vec3 u = a * Vec3(xs[size_t(i)], ys[size_t(i)], zs[size_t(i)]) + t;
      double best = 1e300;
      bool in = true;
      for (int k = 0; k < 3; ++k) {
        const double e = ext(k) - std::abs(u(k));
        in = in && e >= thr;
        best = std::min(best, e);
      }
      sum += in ? best * best : 0.0;
    }
    return sum;
  };
  ukmd::BoxPoseGrad<double> g;
  const double v = ukmd::box_penetration<double>(xs.data(), ys.data(), zs.data(), n, A, b, z, thr, &g);
  CHECK(v > 0);
  CHECK(v == doctest::Approx(twin(A, b, z)).epsilon(1e-12));
  CHECK(ukmd::box_penetration<double>(xs.data(), ys.data(), zs.data(), n, A, b, z, thr) == v);
  // a point just inside a face by less than the threshold does not count
  const double xin = 0.6 - 0.0005, yin = 0.0, zin = 0.0;
  CHECK(ukmd::box_penetration<double>(&xin, &yin, &zin, 1, Mat3::Identity(), Vec3::Zero(), z, thr) == 0.0);
  const double h = 1e-6;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      Mat3 ap = A, am = A;
      ap(r, c) += h, am(r, c) -= h;
      CHECK(g.dA(r, c) == doctest::Approx((twin(ap, b, z) - twin(am, b, z)) / (2 * h)).epsilon(1e-5));
    }
    Vec3 bp = b, bm = b, zp = z, zm = z;
    bp(r) += h, bm(r) -= h, zp(r) += h, zm(r) -= h;
    CHECK(g.db(r) == doctest::Approx((twin(A, bp, z) - twin(A, bm, z)) / (2 * h)).epsilon(1e-5));
    CHECK(g.dz(r) == doctest::Approx((twin(A, b, zp) - twin(A, b, zm)) / (2 * h)).epsilon(1e-5));
  }
}
