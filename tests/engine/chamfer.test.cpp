// GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsics where Eigen's packets
// are inlined here (GCC bug 105593, as in pipeline/src/motion/motion_loss.cpp); silenced before
// immintrin.h is first read.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include "ukmd/engine/chamfer.h"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"

namespace {

using ukmd::ChamferIsa;
using ukmd::ChamferOptions;
using ukmd::ChamferPath;
using ukmd::Points;
using ukmd::PointsD;

Points random_cloud(ukmd::Rng& rng, int64_t n, float offset = 0.0f, float scale = 1.0f) {
  Points P(n, 3);
  for (int64_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) P(i, d) = offset + scale * static_cast<float>(rng.uniform(-1, 1));
  return P;
}

// Every configuration a test sweeps: each compiled ISA of the brute path, and the KD-tree.
std::vector<ChamferOptions> all_paths() {
  std::vector<ChamferOptions> v;
  for (ChamferIsa isa : {ChamferIsa::Best, ChamferIsa::Avx2, ChamferIsa::Scalar}) {
    ChamferOptions o;
    o.path = ChamferPath::Brute;
    o.isa = isa;
    v.push_back(o);
  }
  ChamferOptions kd;
  kd.path = ChamferPath::KdTree;
  v.push_back(kd);
  return v;
}

// Our nearest index must be the oracle's, or a neighbour at the same distance (a tie up to
// float rounding of the candidate metric).
void check_nn(const PointsD& Q, const PointsD& T, const std::vector<int32_t>& ours, const std::vector<int32_t>& oracle,
              double tol_abs) {
  for (size_t i = 0; i < ours.size(); ++i) {
    if (ours[i] == oracle[i]) continue;
    const auto qi = static_cast<Eigen::Index>(i);
    const double a = (Q.row(qi) - T.row(ours[i])).squaredNorm();
    const double b = (Q.row(qi) - T.row(oracle[i])).squaredNorm();
    CAPTURE(i);
    CHECK(std::abs(a - b) <= tol_abs);
  }
}

void check_against_oracle(const Points& X, const Points& Y, const ChamferOptions& opt, double rel = 1e-5) {
  const PointsD Xd = X.cast<double>(), Yd = Y.cast<double>();
  std::vector<int32_t> xnn, ynn;
  const double ref = ukmd::chamfer_reference<double>(Xd, Yd, &xnn, &ynn);
  const ukmd::ChamferResult r = ukmd::chamfer(X, Y, opt);
  CAPTURE(static_cast<int>(opt.isa));
  CAPTURE(static_cast<int>(opt.path));
  CAPTURE(X.rows());
  CAPTURE(Y.rows());
  CHECK(std::abs(r.value[0] - ref) <= rel * std::abs(ref) + 1e-12);
  // candidate-metric rounding is relative to the pair's spread (|p - mean|^2 <= 3 here)
  const double tie = 1e-5;
  check_nn(Xd, Yd, r.x_nn, xnn, tie);
  check_nn(Yd, Xd, r.y_nn, ynn, tie);
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    CHECK(r.x_sq_dist[static_cast<size_t>(i)] ==
          doctest::Approx((Xd.row(i) - Yd.row(r.x_nn[static_cast<size_t>(i)])).squaredNorm()).epsilon(1e-6));
}

}  // namespace

TEST_CASE("chamfer matches a double brute-force oracle on random clouds, every path") {
  ukmd::Rng rng(11);
  const std::vector<std::pair<int64_t, int64_t>> sizes = {{1, 1},     {1, 7},      {3, 17},   {16, 16},  {33, 5},
                                                          {100, 257}, {1000, 999}, {1, 3000}, {2049, 31}};
  for (const auto& [nx, ny] : sizes) {
    const Points X = random_cloud(rng, nx), Y = random_cloud(rng, ny);
    for (const ChamferOptions& o : all_paths()) check_against_oracle(X, Y, o);
  }
}

TEST_CASE("chamfer keeps ~1e-5 relative accuracy far from the origin (centred kernels)") {
  ukmd::Rng rng(12);
  // a unit-sized object 1000 units away: |y|^2 - 2 x.y alone would lose everything
  const Points X = random_cloud(rng, 300, 1000.0f, 0.05f), Y = random_cloud(rng, 400, 1000.0f, 0.05f);
  for (const ChamferOptions& o : all_paths()) check_against_oracle(X, Y, o, 2e-5);
}

TEST_CASE("chamfer degenerate inputs: duplicates, coincident clouds, single points") {
  ukmd::Rng rng(13);
  SUBCASE("coincident clouds give 0 and each point finds itself (or its duplicate)") {
    const Points X = random_cloud(rng, 77);
    for (const ChamferOptions& o : all_paths()) {
      const auto r = ukmd::chamfer(X, X, o);
      CHECK(r.value[0] == 0.0f);
      for (size_t i = 0; i < r.x_nn.size(); ++i) CHECK(r.x_nn[i] == static_cast<int32_t>(i));
    }
  }
  SUBCASE("all-duplicate target: exact ties resolve to the smallest index on every path") {
    Points Y(40, 3);
    Y.rowwise() = Eigen::RowVector3f(0.25f, -0.5f, 1.0f);
    const Points X = random_cloud(rng, 21);
    for (const ChamferOptions& o : all_paths()) {
      const auto r = ukmd::chamfer(X, Y, o);
      for (int32_t j : r.x_nn) CHECK(j == 0);
      check_against_oracle(X, Y, o);
    }
  }
  SUBCASE("single point against a cloud and a point against itself") {
    const Points Y = random_cloud(rng, 500);
    Points X(1, 3);
    X << 0.1f, 0.2f, 0.3f;
    for (const ChamferOptions& o : all_paths()) {
      check_against_oracle(X, Y, o);
      CHECK(ukmd::chamfer(X, X, o).value[0] == 0.0f);
    }
  }
  SUBCASE("rejects empty clouds and bad offsets") {
    const Points X = random_cloud(rng, 4), E(0, 3);
    CHECK_THROWS_AS(ukmd::chamfer(X, E), std::invalid_argument);
    ukmd::ChamferResult r;
    const int64_t bad[2] = {0, 3};
    const int64_t ok[2] = {0, 4};
    CHECK_THROWS_AS(ukmd::chamfer_forward(X, bad, X, ok, r), std::invalid_argument);
  }
}

TEST_CASE("chamfer batch equals per-pair calls and is identical for 1 and 2 threads") {
  ukmd::Rng rng(14);
  const std::vector<int64_t> nx = {1024, 17, 300, 1, 513, 2048}, ny = {1024, 900, 5, 64, 513, 100};
  std::vector<int64_t> xo = {0}, yo = {0};
  for (size_t p = 0; p < nx.size(); ++p) xo.push_back(xo.back() + nx[p]), yo.push_back(yo.back() + ny[p]);
  const Points X = random_cloud(rng, xo.back()), Y = random_cloud(rng, yo.back());
  const int saved = ukmd::num_threads();
  for (const ChamferOptions& o : all_paths()) {
    ukmd::ChamferResult r1, r2;
    ukmd::ChamferWorkspace ws;
    ukmd::set_num_threads(1);
    ukmd::chamfer_forward(X, xo, Y, yo, r1, o, &ws);
    ukmd::set_num_threads(2);
    ukmd::chamfer_forward(X, xo, Y, yo, r2, o, &ws);
    CHECK(r1.value == r2.value);
    CHECK(r1.x_nn == r2.x_nn);
    CHECK(r1.y_nn == r2.y_nn);
    CHECK(r1.x_sq_dist == r2.x_sq_dist);
    for (size_t p = 0; p < nx.size(); ++p) {
      const Points Xp = X.middleRows(xo[p], nx[p]), Yp = Y.middleRows(yo[p], ny[p]);
      const auto s = ukmd::chamfer(Xp, Yp, o);
      CHECK(s.value[0] == r2.value[p]);
      for (int64_t i = 0; i < nx[p]; ++i)
        CHECK(s.x_nn[static_cast<size_t>(i)] == r2.x_nn[static_cast<size_t>(xo[p] + i)]);
    }
  }
  ukmd::set_num_threads(saved);
}

TEST_CASE("chamfer brute and KD-tree paths agree, and Auto picks the tree for big targets") {
  ukmd::Rng rng(15);
  const Points X = random_cloud(rng, 3000), Y = random_cloud(rng, 20000);
  ChamferOptions brute, kd, autop;
  brute.path = ChamferPath::Brute;
  kd.path = ChamferPath::KdTree;
  const auto a = ukmd::chamfer(X, Y, brute), b = ukmd::chamfer(X, Y, kd), c = ukmd::chamfer(X, Y, autop);
  CHECK(a.value[0] == doctest::Approx(b.value[0]).epsilon(1e-6));
  CHECK(b.value[0] == c.value[0]);
  int differ = 0;
  for (size_t i = 0; i < a.x_nn.size(); ++i) {
    if (a.x_nn[i] != b.x_nn[i]) ++differ;
    CHECK(a.x_sq_dist[i] == doctest::Approx(b.x_sq_dist[i]).epsilon(1e-5));
  }
  for (size_t j = 0; j < a.y_nn.size(); ++j) CHECK(a.y_sq_dist[j] == doctest::Approx(b.y_sq_dist[j]).epsilon(1e-5));
  CHECK(differ <= 2);  // near-ties only
}

TEST_CASE("chamfer backward equals the double reference and central differences") {
  ukmd::Rng rng(16);
  const Points X = random_cloud(rng, 37), Y = random_cloud(rng, 53);
  const auto r = ukmd::chamfer(X, Y);
  Points dX = Points::Zero(X.rows(), 3), dY = Points::Zero(Y.rows(), 3);
  const int64_t xo[2] = {0, X.rows()}, yo[2] = {0, Y.rows()};
  const float g = 0.7f;
  ukmd::chamfer_backward(X, xo, Y, yo, r, std::span<const float>(&g, 1), &dX, &dY);

  const PointsD Xd = X.cast<double>(), Yd = Y.cast<double>();
  std::vector<int32_t> xnn, ynn;
  ukmd::chamfer_reference<double>(Xd, Yd, &xnn, &ynn);
  PointsD gX = PointsD::Zero(X.rows(), 3), gY = PointsD::Zero(Y.rows(), 3);
  ukmd::chamfer_reference_backward<double>(Xd, Yd, xnn, ynn, 0.7, gX, gY);
  CHECK((dX.cast<double>() - gX).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((dY.cast<double>() - gY).cwiseAbs().maxCoeff() < 1e-6);

  // central differences of the double reference (nearest neighbours are locally constant)
  const double h = 1e-6;
  for (int k = 0; k < 12; ++k) {
    const auto i = static_cast<Eigen::Index>(rng.below(static_cast<uint64_t>(X.rows())));
    const int d = static_cast<int>(rng.below(3));
    PointsD Xp = Xd, Xm = Xd;
    Xp(i, d) += h, Xm(i, d) -= h;
    const double fd =
        0.7 * (ukmd::chamfer_reference<double>(Xp, Yd) - ukmd::chamfer_reference<double>(Xm, Yd)) / (2 * h);
    CAPTURE(i);
    CHECK(gX(i, d) == doctest::Approx(fd).epsilon(1e-6));
    PointsD Yp = Yd, Ym = Yd;
    Yp(i, d) += h, Ym(i, d) -= h;
    const double fy =
        0.7 * (ukmd::chamfer_reference<double>(Xd, Yp) - ukmd::chamfer_reference<double>(Xd, Ym)) / (2 * h);
    CHECK(gY(i, d) == doctest::Approx(fy).epsilon(1e-6));
  }
}

TEST_CASE("chamfer tile and block edges: counts around 16/32/64, ties across and inside blocks") {
  // The AVX-512 kernel takes queries 16 per vector, up to 4 vectors per tile, and targets in
  // min-blocks of 16 with a partial last block; these sizes hit every K and block remainder.
  ukmd::Rng rng(17);
  const std::vector<int64_t> counts = {2, 15, 16, 17, 31, 32, 33, 47, 48, 49, 63, 64, 65, 96, 127, 129};
  for (int64_t nx : counts)
    for (int64_t ny : {int64_t{1}, int64_t{31}, int64_t{32}, int64_t{33}, int64_t{65}, int64_t{100}}) {
      const Points X = random_cloud(rng, nx), Y = random_cloud(rng, ny);
      for (const ChamferOptions& o : all_paths()) check_against_oracle(X, Y, o);
    }
  SUBCASE("exact duplicates in different blocks and in the partial last block: smallest index") {
    const int64_t ny = 100;  // blocks [0, 16), ..., [80, 96) and the partial [96, 100)
    Points Y = random_cloud(rng, ny, 0.0f, 1.0f);
    Points X = random_cloud(rng, 70, 5.0f, 0.01f);  // far away: only the planted copies matter
    const Eigen::RowVector3f near(5.0f, 5.0f, 5.0f);
    for (int64_t j : {97, 99, 40, 64}) Y.row(j) = near;  // smallest planted index: 40
    for (const ChamferOptions& o : all_paths()) {
      const auto r = ukmd::chamfer(X, Y, o);
      for (int32_t j : r.x_nn) CHECK(j == 40);
    }
    Y.row(40) = Y.row(64) = Eigen::RowVector3f(-1.0f, -1.0f, -1.0f);  // now only the last block
    for (const ChamferOptions& o : all_paths()) {
      const auto r = ukmd::chamfer(X, Y, o);
      for (int32_t j : r.x_nn) CHECK(j == 97);
    }
  }
}

namespace {

// X centred on c as a NearestCloud.
ukmd::NearestCloud prepared(const Points& X, const Eigen::RowVector3f& c) {
  ukmd::NearestCloud out;
  out.resize(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) out.set(i, X(i, 0) - c[0], X(i, 1) - c[1], X(i, 2) - c[2]);
  return out;
}

}  // namespace

TEST_CASE("nearest on prepared clouds: the double oracle on every ISA, and chamfer's own indices") {
  ukmd::Rng rng(23);
  for (int64_t nq : {1, 15, 33, 64, 65, 200})
    for (int64_t nt : {1, 31, 32, 33, 100, 1000}) {
      const Points Q = random_cloud(rng, nq), T = random_cloud(rng, nt);
      // chamfer_forward centres a pair on the mean of both clouds, in double
      const Eigen::RowVector3f c =
          ((Q.cast<double>().colwise().sum() + T.cast<double>().colwise().sum()) / double(nq + nt)).cast<float>();
      const ukmd::NearestCloud PQ = prepared(Q, c), PT = prepared(T, c);
      const PointsD Qd = Q.cast<double>(), Td = T.cast<double>();
      std::vector<int32_t> oracle, unused;
      ukmd::chamfer_reference<double>(Qd, Td, &oracle, &unused);
      CAPTURE(nq);
      CAPTURE(nt);
      for (ChamferIsa isa : {ChamferIsa::Best, ChamferIsa::Avx2, ChamferIsa::Scalar}) {
        CAPTURE(static_cast<int>(isa));
        std::vector<int32_t> nn(size_t(nq), -1);
        ukmd::nearest(PQ, PT, nn.data(), isa);
        check_nn(Qd, Td, nn, oracle, 1e-5);
        ChamferOptions o;
        o.path = ChamferPath::Brute, o.isa = isa;
        if (isa != ChamferIsa::Scalar) CHECK(nn == ukmd::chamfer(Q, T, o).x_nn);  // the same kernel
      }
    }
  SUBCASE("exact duplicates: the smallest index, also in the partial last block") {
    Points T = random_cloud(rng, 100);
    for (int64_t j : {97, 99, 40, 64}) T.row(j) = Eigen::RowVector3f(5.0f, 5.0f, 5.0f);
    const Points Q = random_cloud(rng, 20, 5.0f, 0.01f);
    const Eigen::RowVector3f c(1.0f, 1.0f, 1.0f);
    for (ChamferIsa isa : {ChamferIsa::Best, ChamferIsa::Avx2, ChamferIsa::Scalar}) {
      std::vector<int32_t> nn(20, -1);
      ukmd::nearest(prepared(Q, c), prepared(T, c), nn.data(), isa);
      for (int32_t j : nn) CHECK(j == 40);
    }
  }
  SUBCASE("a cloud not sized by resize, or an empty target, is refused") {
    ukmd::NearestCloud q = prepared(random_cloud(rng, 5), {0, 0, 0}), t;
    std::vector<int32_t> nn(5);
    CHECK_THROWS(ukmd::nearest(q, t, nn.data()));
    t = prepared(random_cloud(rng, 5), {0, 0, 0});
    t.x.pop_back();
    CHECK_THROWS(ukmd::nearest(q, t, nn.data()));
  }
}

TEST_CASE("nearest on space-ordered clouds: the unordered kernel's indices exactly, on every ISA") {
  ukmd::Rng rng(41);
  // a surface-like cloud (a bent sheet) and a volume cloud, moved apart or overlapping
  auto sheet = [&](int64_t n, float off) {
    Points P(n, 3);
    for (int64_t i = 0; i < n; ++i) {
      const float u = float(rng.uniform(-1, 1)), v = float(rng.uniform(-1, 1));
      P.row(i) = Eigen::RowVector3f(u + off, 0.3f * u * u, v);
    }
    return P;
  };
  auto order = [](ukmd::NearestCloud c, bool on) {
    if (on) c.order_by_space(0);
    return c;
  };
  for (int64_t nq : {1, 17, 64, 100, 513, 1024})
    for (int64_t nt : {1, 16, 33, 250, 1024}) {
      for (int shape = 0; shape < 3; ++shape) {
        const Points Q = shape == 0 ? random_cloud(rng, nq) : sheet(nq, shape == 2 ? 0.5f : 0.0f);
        Points T = shape == 0 ? random_cloud(rng, nt, 0.3f) : sheet(nt, 0.0f);
        if (nt > 20) T.row(nt / 2) = T.row(3), T.row(nt - 1) = T.row(3);  // exact duplicates: ties
        const Eigen::RowVector3f c(0.1f, 0.0f, 0.0f);
        const ukmd::NearestCloud PQ = prepared(Q, c), PT = prepared(T, c);
        CAPTURE(nq);
        CAPTURE(nt);
        CAPTURE(shape);
        for (ChamferIsa isa : {ChamferIsa::Best, ChamferIsa::Avx2, ChamferIsa::Scalar}) {
          CAPTURE(static_cast<int>(isa));
          std::vector<int32_t> plain(size_t(nq), -1);
          ukmd::nearest(PQ, PT, plain.data(), isa);
          for (int mode = 1; mode < 4; ++mode) {
            std::vector<int32_t> nn(size_t(nq), -1);
            ukmd::nearest(order(PQ, mode & 1), order(PT, mode & 2), nn.data(), isa);
            CAPTURE(mode);
            if (isa == ChamferIsa::Avx2) {  // ties go to the first slot: the same distances
              for (int64_t i = 0; i < nq; ++i)
                CHECK((Q.row(i) - T.row(nn[size_t(i)])).squaredNorm() ==
                      doctest::Approx((Q.row(i) - T.row(plain[size_t(i)])).squaredNorm()).epsilon(1e-5));
            } else {
              CHECK(nn == plain);
            }
          }
        }
      }
    }
  SUBCASE("a multiset (every point 60 times): ties across blocks go to the smallest caller index") {
    const Points U = random_cloud(rng, 10);
    Points T(600, 3);
    for (int64_t j = 0; j < 600; ++j) T.row(j) = U.row((j * 7) % 10);
    const Points Q = random_cloud(rng, 700);
    ukmd::NearestCloud PQ = prepared(Q, {0, 0, 0}), PT = prepared(T, {0, 0, 0});
    std::vector<int32_t> plain(700), nn(700);
    ukmd::nearest(PQ, PT, plain.data());
    PQ.order_by_space(), PT.order_by_space();
    ukmd::nearest(PQ, PT, nn.data());
    CHECK(nn == plain);
    for (int32_t j : nn) CHECK(j < 10);  // the first copy of each point
  }
  SUBCASE("a non-finite point: its cloud is not ordered, and an ordered query cloud gets the plain answers") {
    for (const float bad : {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::quiet_NaN(), 3e19f}) {
      CAPTURE(bad);
      Points T = random_cloud(rng, 700), Q = random_cloud(rng, 600), Qbad = Q;
      T(5, 1) = bad, Qbad(7, 0) = bad;
      ukmd::NearestCloud PT = prepared(T, {0, 0, 0}), PQbad = prepared(Qbad, {0, 0, 0});
      PT.order_by_space(), PQbad.order_by_space();
      CHECK(PT.index.empty());
      CHECK(PQbad.index.empty());
      ukmd::NearestCloud PQ = prepared(Q, {0, 0, 0});
      std::vector<int32_t> plain(600), nn(600);
      ukmd::nearest(PQ, PT, plain.data());
      PQ.order_by_space();  // finite: ordered, against the target no bound holds for
      CHECK(PQ.index.size() == 600);
      ukmd::nearest(PQ, PT, nn.data());
      CHECK(nn == plain);
    }
  }
  SUBCASE("set() after the order writes each caller index to its slot; resize keeps the order") {
    const Points Q = random_cloud(rng, 300), T = random_cloud(rng, 200);
    ukmd::NearestCloud PQ = prepared(Q, {0, 0, 0}), PT = prepared(T, {0, 0, 0});
    PQ.order_by_space(0), PT.order_by_space(0);
    const Points Q2 = random_cloud(rng, 300, 0.1f);  // the cloud moved
    PQ.resize(300);
    for (int64_t i = 0; i < 300; ++i) PQ.set(i, Q2(i, 0), Q2(i, 1), Q2(i, 2));
    CHECK(PQ.index.size() == 300);
    std::vector<int32_t> nn(300), plain(300);
    ukmd::nearest(PQ, PT, nn.data());
    ukmd::nearest(prepared(Q2, {0, 0, 0}), prepared(T, {0, 0, 0}), plain.data());
    CHECK(nn == plain);
    PQ.resize(301);
    CHECK(PQ.index.empty());
    PQ.order_by_space();  // below the default 512 points: left as it is
    CHECK(PQ.index.empty());
  }
}

TEST_CASE("chamfer_pair: chamfer's value and indices bit for bit, on every ISA") {
  ukmd::Rng rng(31);
  ukmd::NearestCloud ws[2];
  for (int64_t nx : {1, 17, 64, 128, 300})
    for (int64_t ny : {1, 33, 128, 257}) {
      const Points X = random_cloud(rng, nx, 0.2f), Y = random_cloud(rng, ny, -0.1f, 0.8f);
      CAPTURE(nx);
      CAPTURE(ny);
      for (ChamferIsa isa : {ChamferIsa::Best, ChamferIsa::Avx2, ChamferIsa::Scalar}) {
        CAPTURE(static_cast<int>(isa));
        ChamferOptions o;
        o.path = ChamferPath::Brute, o.isa = isa;
        const ukmd::ChamferResult ref = ukmd::chamfer(X, Y, o);
        std::vector<int32_t> xn, yn;
        const float v = ukmd::chamfer_pair(X, Y, xn, yn, ws, isa);
        CHECK(v == ref.value[0]);
        CHECK(xn == ref.x_nn);
        CHECK(yn == ref.y_nn);
      }
    }
  std::vector<int32_t> xn, yn;
  CHECK_THROWS(ukmd::chamfer_pair(Points(0, 3), random_cloud(rng, 4), xn, yn, ws));
}

TEST_CASE("chamfer_scatter and chamfer_affine: the double reference gradient and central differences") {
  ukmd::Rng rng(29);
  const PointsD P = random_cloud(rng, 23).cast<double>(), Y = random_cloud(rng, 31).cast<double>();
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A(r, c) = (r == c ? 1.0 : 0.0) + 0.3 * rng.uniform(-1, 1);
  const Eigen::RowVector3d b(0.1, -0.2, 0.05);
  const auto moved = [&](const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>& a, const Eigen::RowVector3d& t) {
    PointsD X = P * a.transpose();
    X.rowwise() += t;
    return X;
  };
  const PointsD X = moved(A, b);
  std::vector<int32_t> xnn, ynn;
  const double cd = ukmd::chamfer_reference<double>(X, Y, &xnn, &ynn);
  const double weight = 0.7;
  // the scatter is the reference backward
  PointsD dX = PointsD::Zero(X.rows(), 3), dY = PointsD::Zero(Y.rows(), 3);
  PointsD rX = dX, rY = dY;
  ukmd::chamfer_scatter<double>(X.data(), X.rows(), Y.data(), Y.rows(), xnn.data(), ynn.data(), weight, dX.data(),
                                dY.data());
  ukmd::chamfer_reference_backward<double>(X, Y, xnn, ynn, weight, rX, rY);
  CHECK((dX - rX).cwiseAbs().maxCoeff() < 1e-14);
  CHECK((dY - rY).cwiseAbs().maxCoeff() < 1e-14);
  // the affine chain: value, dA = sum_i g_i P_i^T, db = sum_i g_i, against central differences
  // of weight * CD(A P + b, Y) (neighbours are locally constant for generic points)
  double dA[9] = {}, db[3] = {};
  const double v = ukmd::chamfer_affine<double>(P.data(), X.data(), X.rows(), Y.data(), Y.rows(), xnn.data(),
                                                ynn.data(), weight, dA, db);
  CHECK(v == doctest::Approx(weight * cd).epsilon(1e-13));
  const double h = 1e-6;
  const auto f = [&](const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>& a, const Eigen::RowVector3d& t) {
    return weight * ukmd::chamfer_reference<double>(moved(a, t), Y);
  };
  for (int k = 0; k < 9; ++k) {
    auto ap = A, am = A;
    ap.data()[k] += h, am.data()[k] -= h;
    CHECK(dA[k] == doctest::Approx((f(ap, b) - f(am, b)) / (2 * h)).epsilon(1e-6));
  }
  for (int k = 0; k < 3; ++k) {
    Eigen::RowVector3d bp = b, bm = b;
    bp[k] += h, bm[k] -= h;
    CHECK(db[k] == doctest::Approx((f(A, bp) - f(A, bm)) / (2 * h)).epsilon(1e-6));
  }
  // dA += (accumulates), and a null gradient gives the value alone
  ukmd::chamfer_affine<double>(P.data(), X.data(), X.rows(), Y.data(), Y.rows(), xnn.data(), ynn.data(), weight, dA,
                               db);
  double dA1[9] = {}, db1[3] = {};
  ukmd::chamfer_affine<double>(P.data(), X.data(), X.rows(), Y.data(), Y.rows(), xnn.data(), ynn.data(), weight, dA1,
                               db1);
  CHECK(dA[4] == doctest::Approx(2 * dA1[4]));
  CHECK(ukmd::chamfer_affine<double>(P.data(), X.data(), X.rows(), Y.data(), Y.rows(), xnn.data(), ynn.data(), weight,
                                     nullptr, nullptr) == v);
}
