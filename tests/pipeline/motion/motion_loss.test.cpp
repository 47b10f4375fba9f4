// The fused motion loss: gradient against central differences (double, the project's
// grad-check harness), term switches, priors at fixed parameters, ranges, inits, snapping.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "pipeline/motion_fixture.h"
#include "ukmd/autodiff/gradcheck.h"
#include "ukmd/pipeline/motion/motion_init.h"
#include "ukmd/pipeline/motion/motion_loss.h"
#include "ukmd/pipeline/motion/motion_range.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

// L_st as one tape node over (source block, pair block), so that the harness can check the
// fused hand-written backward. saved = the 26 partials from the forward pass.
ad::Var<double> loss_node(ad::Tape<double>& t, const MotionJoint& s, const MotionJoint& tg, const MotionConfig& cfg,
                          ad::Var<double> sp, ad::Var<double> pp) {
  const uint32_t id =
      t.add_node("motion_pair_loss", ad::Shape{}, {sp, pp}, [](ad::Tape<double>& tape, const ad::Node<double>& n) {
        for (uint32_t k = 0; k < 2; ++k) {
          const ad::Node<double>& in = tape.input(n, k);
          if (!in.grad) continue;
          const double* g = n.saved + (k == 0 ? 0 : kSourceParams);
          for (int64_t i = 0; i < in.numel(); ++i) in.grad[i] += n.grad[0] * g[i];
        }
      });
  ad::Node<double>& n = t.node(id);
  n.saved = t.alloc(kSourceParams + kPairParams);
  std::fill(n.saved, n.saved + kSourceParams + kPairParams, 0.0);
  n.value[0] = motion_pair_loss<double>(s, tg, cfg, sp.data(), pp.data(), n.saved, n.saved + kSourceParams);
  return t.finish(id);
}

std::vector<double> pair_point(bool hinge, uint64_t seed) {
  Rng rng(seed);
  std::vector<double> p(kPairParams);
  for (double& x : p) x = rng.uniform(-0.05, 0.05);
  p[pidx::kValue] = hinge ? -0.45 : 0.12;
  for (int i = 0; i < 6; ++i) p[pidx::kDeformM + i] = rng.uniform(0.02, 0.1) * (i % 2 ? 1 : -1);
  return p;
}

}  // namespace

TEST_CASE("motion loss: gradient of the full loss matches central differences") {
  for (int c = 0; c < 3; ++c) {
    const bool hinge = c < 2;
    CAPTURE(c);
    test::SynthOptions o;
    o.hinge = hinge, o.points = hinge ? 48 : 256, o.solid_base = hinge;
    o.values = {hinge ? -0.5f : 0.15f};
    const test::Synthetic syn = test::make_synthetic(o);
    MotionConfig cfg = MotionConfig::make(hinge ? MotionType::kRotation : MotionType::kTranslation);
    // a pivot and value where every term is active (detach, collision, centre detach)
    const Vec3f piv = syn.pivot + Vec3f(0.02f, 0.01f, 0.05f);
    std::vector<double> sp = {0.1, 1.0, -0.05, piv[0], piv[1], piv[2]};
    // slider: sideways, into the side wall (the drawer runs in an opening of the front face)
    if (!hinge) sp[0] = 1.0, sp[1] = -0.08, sp[2] = 0.05;
    ad::GradFunction f = [&](ad::Tape<double>& t, std::span<const ad::Var<double>> x) {
      return loss_node(t, syn.joints[0], syn.joints[1], cfg, x[0], x[1]);
    };
    ad::GradInput a{ad::Shape{kSourceParams}, sp, true};
    ad::GradInput b{ad::Shape{kPairParams}, pair_point(hinge, 3), true};
    if (c == 1) b.value[pidx::kValue] = 0.6;  // swings into the body: collision active
    ad::GradCheckOptions opt;
    opt.eps = 1e-6, opt.tol = 1e-4, opt.max_checked = 26;
    const ad::GradCheckResult r = ad::grad_check(f, {a, b}, opt);
    CHECK_MESSAGE(r.ok, r.message << " (checked " << r.checked << ", skipped " << r.skipped << ")");
    CHECK(r.checked >= 20);
    // every term contributes at this point, so the check covers all of them
    LossTerms T;
    std::vector<double> pp = b.value;
    motion_pair_loss<double>(syn.joints[0], syn.joints[1], cfg, sp.data(), pp.data(), nullptr, nullptr, &T);
    CHECK(T.rec > 0);
    CHECK(T.small > 0);
    CHECK(T.local > 0);
    CHECK(T.deform > 0);
    if (hinge) CHECK(T.center_detach > 0);
    if (c != 0) CHECK(T.collision > 0);
    CHECK(T.detach > 0);
    MESSAGE("terms rec " << T.rec << " small " << T.small << " local " << T.local << " col " << T.collision << " det "
                         << T.detach << " cdet " << T.center_detach << " def " << T.deform);
  }
}

TEST_CASE("motion loss: each term on its own matches central differences") {
  // One term beside the reconstruction at a time, at the points of the full check where it is
  // active: c 0 a hinge, c 1 a hinge swung into the body, c 2 a slider pushed into the wall.
  using Flag = bool MotionTerms::*;
  const std::pair<const char*, Flag> kTerms[] = {
      {"small", &MotionTerms::small_motion},          {"local", &MotionTerms::local_align},
      {"collision", &MotionTerms::collision},         {"detach", &MotionTerms::detach},
      {"center_detach", &MotionTerms::center_detach}, {"deform", &MotionTerms::deform}};
  for (int c = 0; c < 3; ++c) {
    const bool hinge = c < 2;
    test::SynthOptions o;
    o.hinge = hinge, o.points = hinge ? 48 : 256, o.solid_base = hinge;
    o.values = {hinge ? -0.5f : 0.15f};
    const test::Synthetic syn = test::make_synthetic(o);
    const Vec3f piv = syn.pivot + Vec3f(0.02f, 0.01f, 0.05f);
    std::vector<double> sp = {0.1, 1.0, -0.05, piv[0], piv[1], piv[2]};
    if (!hinge) sp[0] = 1.0, sp[1] = -0.08, sp[2] = 0.05;
    std::vector<double> pp = pair_point(hinge, 3);
    if (c == 1) pp[pidx::kValue] = 0.6;
    for (const auto& term : kTerms) {
      const std::string name = term.first;  // not a structured binding: CAPTURE's lambda takes it
      const Flag flag = term.second;
      if (!hinge && name == "center_detach") continue;  // a hinge term
      if (c == 0 && name == "collision") continue;      // inactive at rest-side swing
      CAPTURE(c);
      CAPTURE(name);
      MotionConfig cfg = MotionConfig::make(hinge ? MotionType::kRotation : MotionType::kTranslation);
      cfg.terms = MotionTerms{false, false, false, false, false, false};
      cfg.terms.*flag = true;
      LossTerms T;
      motion_pair_loss<double>(syn.joints[0], syn.joints[1], cfg, sp.data(), pp.data(), nullptr, nullptr, &T);
      CHECK(T.total() > T.rec);  // the term is active here, so the check covers it
      ad::GradFunction f = [&](ad::Tape<double>& t, std::span<const ad::Var<double>> x) {
        return loss_node(t, syn.joints[0], syn.joints[1], cfg, x[0], x[1]);
      };
      ad::GradCheckOptions opt;
      opt.eps = 1e-6, opt.tol = 1e-4, opt.max_checked = 26;
      const ad::GradCheckResult r =
          ad::grad_check(f, {{ad::Shape{kSourceParams}, sp, true}, {ad::Shape{kPairParams}, pp, true}}, opt);
      CHECK_MESSAGE(r.ok, r.message << " (checked " << r.checked << ", skipped " << r.skipped << ")");
    }
  }
}

TEST_CASE("motion loss: float and double agree, switched-off terms vanish") {
  test::SynthOptions o;
  o.points = 128;
  const test::Synthetic syn = test::make_synthetic(o);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  const std::vector<double> spd = {0, 1, 0, syn.pivot[0], syn.pivot[1], syn.pivot[2]};
  const std::vector<double> ppd = pair_point(true, 5);
  std::vector<float> spf(spd.begin(), spd.end()), ppf(ppd.begin(), ppd.end());
  std::vector<double> gsd(kSourceParams), gpd(kPairParams);
  std::vector<float> gsf(kSourceParams), gpf(kPairParams);
  const double ld =
      motion_pair_loss<double>(syn.joints[0], syn.joints[2], cfg, spd.data(), ppd.data(), gsd.data(), gpd.data());
  const float lf =
      motion_pair_loss<float>(syn.joints[0], syn.joints[2], cfg, spf.data(), ppf.data(), gsf.data(), gpf.data());
  CHECK(lf == doctest::Approx(ld).epsilon(1e-4));
  for (int i = 0; i < kPairParams; ++i) CHECK(gpf[i] == doctest::Approx(gpd[i]).epsilon(2e-3).scale(1e-5));
  MotionConfig off = cfg;
  off.terms = MotionTerms{false, false, false, false, false, false};
  LossTerms T;
  motion_pair_loss<double>(syn.joints[0], syn.joints[2], off, spd.data(), ppd.data(), nullptr, nullptr, &T);
  CHECK(T.small == 0);
  CHECK(T.local == 0);
  CHECK(T.collision == 0);
  CHECK(T.detach == 0);
  CHECK(T.center_detach == 0);
  CHECK(T.deform == 0);
  CHECK(T.total() == doctest::Approx(T.rec));
}

TEST_CASE("motion loss: collision rules out the sweep through the body (same end pose)") {
  // The door opened outward by 90 degrees is reached by -pi/2 or by +3pi/2 about the same
  // hinge; the second sweeps through the cabinet (whose cloud has interior geometry). The
  // end pose, hence every other term, is the same; small-motion is off because it rewards
  // |q| up to pi and would hide the comparison, and contact detachment is off because it too
  // penalises the longer sweep (it is checked on its own elsewhere).
  test::SynthOptions o;
  o.points = 1024, o.values = {-float(std::numbers::pi) / 2}, o.jitter_rot = 0, o.jitter_t = 0, o.scale = 0;
  o.solid_base = true, o.door_half_thickness = 0.05f;
  const test::Synthetic syn = test::make_synthetic(o);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  cfg.terms.small_motion = false;
  cfg.terms.detach = false;
  const std::vector<double> sp = {0, 1, 0, syn.pivot[0], syn.pivot[1], syn.pivot[2]};
  std::vector<double> short_way(kPairParams, 0.0), long_way(kPairParams, 0.0);
  short_way[pidx::kValue] = -std::numbers::pi / 2;
  long_way[pidx::kValue] = 3 * std::numbers::pi / 2;
  auto L = [&](const MotionConfig& c, const std::vector<double>& p, LossTerms* t) {
    return motion_pair_loss<double>(syn.joints[0], syn.joints[1], c, sp.data(), p.data(), nullptr, nullptr, t);
  };
  LossTerms ts, tl;
  const double ls = L(cfg, short_way, &ts), ll = L(cfg, long_way, &tl);
  CHECK(tl.rec == doctest::Approx(ts.rec).epsilon(1e-6));  // same end pose
  CHECK(tl.collision > 0);
  CHECK(ts.collision == 0);
  CHECK(ls < ll);
  MotionConfig nocol = cfg;
  nocol.terms.collision = false;
  CHECK(L(nocol, long_way, nullptr) == doctest::Approx(L(nocol, short_way, nullptr)).epsilon(1e-9));
  MESSAGE("short " << ls << " long " << ll << " (collision " << tl.collision << ")");
}

TEST_CASE("motion range: valid targets, bins, confidence (§6.3)") {
  RangeConfig c;  // [C]: the valid values alone, not widened
  c.best_quarter = false, c.extension = 0;
  const std::vector<float> q = {0.31f, 0.52f, 0.8f, 1.21f, -0.1f, 2.0f};
  const std::vector<float> e = {10, 20, 49.9f, 3, 60, 50};
  const MotionRange r = motion_range(MotionType::kRotation, q, e, c);
  CHECK(r.n_valid == 4);
  CHECK(r.n_bins == 4);
  CHECK(r.lo == 0);
  CHECK(r.hi == doctest::Approx(1.21));
  CHECK(r.confidence == doctest::Approx(2 * 4 + 4));
  // two bins only: confidence 0; nothing valid: [0, 0]
  const std::vector<float> q2 = {0.3f, 0.31f, -0.5f}, e2 = {1, 1, 1};
  CHECK(motion_range(MotionType::kRotation, q2, e2, c).confidence == 0);
  const std::vector<float> e3 = {99, 99, 99};
  const MotionRange r3 = motion_range(MotionType::kTranslation, q2, e3, c);
  CHECK(r3.lo == 0);
  CHECK(r3.hi == 0);
  CHECK(r3.n_valid == 0);
  // slider markers 0.04 apart: 0.1 and 0.11 share a marker, -0.2 does not
  const std::vector<float> q4 = {0.1f, 0.11f, -0.2f, 0.3f}, e4 = {1, 1, 1, 1};
  const MotionRange r4 = motion_range(MotionType::kTranslation, q4, e4, c);
  CHECK(r4.n_bins == 3);
  CHECK(r4.lo == doctest::Approx(-0.2));
}

TEST_CASE("motion range: the best quarter of the targets spans it too, and its ends widen") {
  RangeConfig paper;
  paper.best_quarter = false, paper.extension = 0;
  RangeConfig quarter = paper;
  quarter.best_quarter = true;
  // 8 targets, none valid: the best quarter (2: errors 55 and 60) spans the range; validity,
  // bins and confidence stay those of the valid targets
  const std::vector<float> q = {0.2f, -0.5f, 0.9f, 0.4f, 0.1f, 1.3f, -0.2f, 0.6f};
  const std::vector<float> e = {80, 60, 55, 90, 70, 65, 100, 75};
  const MotionRange none = motion_range(MotionType::kRotation, q, e, paper);
  CHECK((none.lo == 0 && none.hi == 0));
  const MotionRange best = motion_range(MotionType::kRotation, q, e, quarter);
  CHECK(best.lo == doctest::Approx(-0.5));
  CHECK(best.hi == doctest::Approx(0.9));
  CHECK(best.n_valid == 0);
  CHECK(best.confidence == 0);
  // errors that are not numbers never count; one target of 4 is the quarter
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const MotionRange skip = motion_range(MotionType::kTranslation, std::vector<float>{0.7f, 0.8f, 0.3f, 0.4f},
                                        std::vector<float>{nan, nan, 80, 70}, quarter);
  CHECK(skip.hi == doctest::Approx(0.4));
  // 5 valid values evenly over [-0.3, 0.5]: each end widens by extension * 0.8 / 4
  const std::vector<float> even = {0.5f, -0.1f, 0.1f, -0.3f, 0.3f}, ok(5, 1.0f);
  for (const double x : {1.0, 0.5}) {
    RangeConfig wide = paper;
    wide.extension = x;
    const MotionRange w = motion_range(MotionType::kTranslation, even, ok, wide);
    CHECK(w.lo == doctest::Approx(-0.3 - 0.2 * x));
    CHECK(w.hi == doctest::Approx(0.5 + 0.2 * x));
    CHECK(w.n_valid == 5);
  }
  // a hinge widens to two whole turns at most, a slider without bound; one value never widens
  RangeConfig wide = paper;
  wide.extension = 1;
  const std::vector<float> far = {-6.0f, 6.0f}, two(2, 1.0f);
  const MotionRange h = motion_range(MotionType::kRotation, far, two, wide);
  CHECK(h.lo == doctest::Approx(-2 * std::numbers::pi));
  CHECK(h.hi == doctest::Approx(2 * std::numbers::pi));
  CHECK(motion_range(MotionType::kTranslation, far, two, wide).hi == doctest::Approx(18.0));
  const MotionRange one = motion_range(MotionType::kRotation, std::vector<float>{0.4f}, std::vector<float>{1}, wide);
  CHECK(one.hi == doctest::Approx(0.4));
}

TEST_CASE("motion inits and axis snapping (§4.8, §4.9)") {
  test::SynthOptions o;
  const test::Synthetic syn = test::make_synthetic(o);
  const MotionJoint& j = syn.joints[0];
  const auto hi = motion_inits(j, MotionConfig::make(MotionType::kRotation));
  const auto si = motion_inits(j, MotionConfig::make(MotionType::kTranslation));
  REQUIRE(hi.size() == 15);
  REQUIRE(si.size() == 2);
  // door: longest axis of its Y-aligned box is vertical (0.7 tall vs 0.5 wide)
  CHECK(std::abs(hi[0].axis.dot(Vec3f::UnitY())) > 0.99f);
  CHECK((hi[0].pivot - j.moving_box.c).norm() < 1e-6f);
  // the 4 farthest face centres come next: the two vertical ends, then the two side edges
  const auto kp = key_points(j.moving_box);
  CHECK((kp[1] - j.moving_box.c).norm() >= (kp[3] - j.moving_box.c).norm());
  CHECK((si[1].pivot - j.moving_box.c).norm() < 1e-6f);
  // slider_box_axes: the 3 axes of the moving part's minimum-volume box, longest first
  MotionConfig sb = MotionConfig::make(MotionType::kTranslation);
  sb.slider_box_axes = true;
  const auto bi = motion_inits(j, sb);
  REQUIRE(bi.size() == 3);
  for (int k = 0; k < 3; ++k) {
    CHECK((bi[size_t(k)].pivot - j.moving_box.c).norm() < 1e-6f);
    CHECK(std::abs(bi[size_t(k)].axis.dot(bi[size_t((k + 1) % 3)].axis)) < 1e-5f);
  }
  CHECK(std::abs(bi[0].axis.dot(axes_by_extent(j.moving_box)[0])) > 1 - 1e-6f);
  // motion_init_count (the work model's count) agrees with motion_inits on every setting
  for (MotionType t : {MotionType::kRotation, MotionType::kTranslation})
    for (int a : {0, 1, 2, 3, 5})
      for (int p : {0, 1, 5, 9})
        for (bool box : {false, true}) {
          MotionConfig c = MotionConfig::make(t);
          c.hinge_axes = a, c.slider_axes = a, c.hinge_pivots = p, c.slider_box_axes = box;
          CHECK(motion_init_count(c) == int(motion_inits(j, c).size()));
        }
  // snapping: near-Y snaps to world Y (sign of the candidate), a 30 degree tilt does not
  const Vec3f snapped = snap_axis(Vec3f(0.05f, -1.0f, 0.02f), j);
  CHECK(std::abs(std::abs(snapped.dot(Vec3f::UnitY())) - 1) < 1e-6f);
  const Vec3f tilted(std::sin(0.5f), std::cos(0.5f), 0);
  CHECK((snap_axis(tilted, j) - tilted.normalized()).norm() < 1e-6f);
}
