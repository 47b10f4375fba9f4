// Motion optimisation end to end on synthetic joints with known motions (fixture: a cabinet
// with a door or a drawer; targets articulated, jittered about +Y, translated and scaled).
// 384-512 points per cloud keep the problems well posed (at 128 the Chamfer's sampling noise
// outweighs what tells the answers apart) and the file within ~30 s; the benchmark runs 1024.
// Where a test is about one property it runs fewer inits or epochs than the paper schedule.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "pipeline/motion_fixture.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/motion/motion.h"
#include "ukmd/pipeline/motion/motion_init.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

constexpr int kPoints = 384;

struct Case {
  test::Synthetic syn;
  std::vector<MotionGroup> groups;
};

Case make_case(bool hinge, int points = kPoints, uint64_t seed = 7) {
  test::SynthOptions o;
  o.hinge = hinge, o.points = points, o.seed = seed;
  Case c{test::make_synthetic(o), {}};
  MotionGroup g;
  g.source = 0;
  for (int i = 1; i < int(c.syn.joints.size()); ++i) g.targets.push_back(i);
  c.groups.push_back(g);
  return c;
}

// Value error with the sign convention of the recovered axis.
float value_error(const MotionFit& f, const test::Synthetic& s) {
  const float sg = f.axis.dot(s.axis) < 0 ? -1.0f : 1.0f;
  float e = 0;
  for (size_t i = 0; i < s.values.size(); ++i) e = std::max(e, std::abs(sg * f.values[i] - s.values[i]));
  return e;
}

void report(const char* what, const MotionFit& f, const test::Synthetic& s) {
  double best[3] = {1e9, 1e9, 1e9};
  const int per = static_cast<int>(f.run_loss.size()) / (f.prealign_option == 0 ? 1 : 1);
  (void)per;
  for (size_t i = 0; i < f.run_loss.size(); ++i) {
    const int o = f.run_loss.size() == 30 ? (i < 15 ? 1 : 2) : 1;
    if (!f.run_pruned[i]) best[o] = std::min(best[o], f.run_loss[i]);
  }
  std::string vals;
  for (size_t i = 0; i < f.values.size(); ++i)
    vals += std::to_string(f.values[i]) + "/" + std::to_string(s.values[i]) + " ";
  MESSAGE(std::string(what) << ": values " << vals << " E_g " << f.group_loss << " (best opt1 " << best[1] << ", opt2 "
                            << best[2] << ") axis err " << test::axis_error_deg(f.axis, s.axis)
                            << " deg, pivot off-line " << test::line_distance(f.pivot, s.pivot, s.axis) / s.diag * 100
                            << " % diag, value err " << value_error(f, s) << ", init " << f.init << " option "
                            << f.prealign_option << ", epochs " << f.epochs);
}

}  // namespace

// 768 points: at 384 the Chamfer's sampling noise alone lets the optimum tilt the axis by
// ~1 degree (the door's point spacing is ~4 cm there), which is the size of the bound.
TEST_CASE("motion fit: hinge recovered from a jittered, scaled door, each pre-align option") {
  const Case c = make_case(true, 768);
  for (int option : {1, 2}) {
    CAPTURE(option);
    MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
    cfg.prealign_option1 = option == 1, cfg.prealign_option2 = option == 2;
    cfg.epochs = 500;  // short schedule for the test (800 in the benchmark)
    const MotionFit f = fit_motion(c.syn.joints, c.groups, cfg)[0];
    report(option == 1 ? "hinge option 1" : "hinge option 2", f, c.syn);
    REQUIRE(f.run_loss.size() == 15);
    CHECK(f.prealign_option == option);
    CHECK(test::axis_error_deg(f.axis, c.syn.axis) < 1.0f);
    // Per-target values: 0.058 rad off at most with option 1 (the 1.2 rad target: the fit
    // splits that target's 0.06 rad jitter about +Y between phi and theta). Option 2 aligns
    // the moving parts first, so a target whose door is open far is turned with it and its
    // value comes out relative (measured: one of five at +0.40 for -1.20); that is why the
    // reference runs both options and keeps the better, which is option 1 here.
    if (option == 1) CHECK(value_error(f, c.syn) < 0.07f);
    // The pivot lies in a valley that only the penalties see (|l|, path terms); without the
    // re-centring jump (pivot_recentre_every = 0) this case ends 16.6% of the diagonal off.
    CHECK(test::line_distance(f.pivot, c.syn.pivot, c.syn.axis) < 0.02f * c.syn.diag);
    CHECK(std::abs(f.axis_snapped.dot(Vec3f::UnitY())) == doctest::Approx(1.0f));
  }
}

TEST_CASE("motion fit: without pivot re-centring the hinge pivot drifts (the reference's behaviour)") {
  const Case c = make_case(true, 384);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  cfg.prealign_option2 = false, cfg.hinge_pivots = 1, cfg.epochs = 500;
  cfg.pivot_recentre_every = 0;
  const MotionFit off = fit_motion(c.syn.joints, c.groups, cfg)[0];
  cfg.pivot_recentre_every = 50;
  const MotionFit on = fit_motion(c.syn.joints, c.groups, cfg)[0];
  const float e_off = test::line_distance(off.pivot, c.syn.pivot, c.syn.axis) / c.syn.diag;
  const float e_on = test::line_distance(on.pivot, c.syn.pivot, c.syn.axis) / c.syn.diag;
  MESSAGE("pivot error: re-centring off " << 100 * e_off << "%, on " << 100 * e_on << "%; E_g " << off.group_loss
                                          << " vs " << on.group_loss);
  CHECK(e_on < 0.5f * e_off);
  CHECK(on.group_loss <= off.group_loss);  // the jump only ever lowers the loss
}

TEST_CASE("motion fit: slider recovered from a jittered drawer, fast reaches paper's answer") {
  const Case s = make_case(false, 512);
  MotionStats ps, fs_stats;
  const MotionFit fs = fit_motion(s.syn.joints, s.groups, MotionConfig::make(MotionType::kTranslation), &ps)[0];
  report("slider paper", fs, s.syn);
  REQUIRE(fs.run_loss.size() == 2);
  CHECK(test::axis_error_deg(fs.axis, s.syn.axis) < 1.0f);
  CHECK(value_error(fs, s.syn) < 0.01f);
  CHECK((fs.axis_snapped - Vec3f::UnitZ()).norm() < 1e-6f);
  const MotionFit ff = fit_motion(s.syn.joints, s.groups,
                                  MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast), &fs_stats)[0];
  report("slider fast", ff, s.syn);
  CHECK(ff.axis_snapped == fs.axis_snapped);
  CHECK(test::axis_error_deg(ff.axis, fs.axis) < 0.5f);
  CHECK(value_error(ff, s.syn) < 0.01f);
  CHECK(ff.group_loss == doctest::Approx(fs.group_loss).epsilon(0.02));
  CHECK(fs_stats.pair_epochs < ps.pair_epochs);
}

// The fast profile's kept runs go on on the coarse subsets and run only their last
// full_epochs at full resolution, each at least a convergence window there; the answer is
// the one of a full phase to the epoch cap.
TEST_CASE("motion fit: fast profile runs only its last full_epochs at full resolution") {
  const Case s = make_case(false, 512);
  MotionConfig cfg = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  REQUIRE(cfg.full_epochs > cfg.converge_window);
  REQUIRE(cfg.coarse_stop);
  MotionConfig capped = cfg;
  capped.full_epochs = 0, capped.coarse_stop = false;
  MotionStats st, cst;
  const MotionFit f = fit_motion(s.syn.joints, s.groups, cfg, &st)[0];
  const MotionFit c = fit_motion(s.syn.joints, s.groups, capped, &cst)[0];
  report("slider, last full_epochs at full", f, s.syn);
  report("slider, full to the cap", c, s.syn);
  const int64_t k = int64_t(s.groups[0].targets.size());
  const int64_t kept = std::count(f.run_pruned.begin(), f.run_pruned.end(), char(0));
  REQUIRE(kept > 0);
  MESSAGE("full pair-epochs " << st.pair_epochs << " against " << cst.pair_epochs << " to the cap");
  CHECK(st.pair_epochs <= kept * cfg.full_epochs * k);
  CHECK(st.pair_epochs >= kept * (cfg.converge_window + 1) * k);
  CHECK(st.pair_epochs < cst.pair_epochs);
  CHECK(f.axis_snapped == c.axis_snapped);
  CHECK(test::axis_error_deg(f.axis, c.axis) < 0.5f);
  CHECK(value_error(f, s.syn) < 0.01f);
  CHECK(f.group_loss == doctest::Approx(c.group_loss).epsilon(0.02));
}

// slider_box_axes: the direction is held at each axis of the drawer's box in turn; the runner
// axis (+Z) wins and is returned exactly, with the displacements.
TEST_CASE("motion fit: slider held at the moving part's box axes") {
  const Case s = make_case(false, 512);
  MotionConfig cfg = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  cfg.slider_box_axes = true;
  const auto inits = motion_inits(s.syn.joints[0], cfg);
  REQUIRE(inits.size() == 3);
  const MotionFit f = fit_motion(s.syn.joints, s.groups, cfg)[0];
  report("slider box axes", f, s.syn);
  REQUIRE(f.run_loss.size() == 3);
  REQUIRE(f.init >= 0);
  CHECK((f.axis - inits[size_t(f.init)].axis).norm() < 1e-6f);  // held, not optimised
  CHECK(test::axis_error_deg(f.axis, s.syn.axis) < 0.5f);
  CHECK(value_error(f, s.syn) < 0.01f);
  for (size_t i = 0; i < f.run_loss.size(); ++i)
    if (int(i) != f.init) CHECK(f.run_loss[i] > f.group_loss);
}

// slider_ybox_axes: the Y-aligned box's axes first, then the OBB's more than 1 degree from them;
// a source whose OBB is pitched 6 degrees off the runner slides along the Y-aligned box's exact
// runner axis instead (the held pitched axes lose the fit).
TEST_CASE("motion fit: slider held at the Y-aligned box axes as well, a pitched box loses") {
  Case s = make_case(false, 512);
  MotionJoint& j = s.syn.joints[0];
  j.moving_box.R = Eigen::AngleAxisf(0.1047f, Vec3f::UnitX()).toRotationMatrix() * j.moving_ybox.R;
  const auto box = axes_by_extent(j.moving_box), ybox = axes_by_extent(j.moving_ybox);
  const auto held = slider_held_axes(j, true);
  REQUIRE(slider_held_axes(j, false).size() == 3);
  REQUIRE(held.size() == 5);  // the X axes coincide
  for (size_t k = 0; k < 3; ++k) CHECK((held[k] - ybox[k]).norm() < 1e-6f);
  for (size_t k = 3; k < 5; ++k) {
    CHECK(std::abs(held[k].x()) < 1e-6f);  // the pitched Y and Z
    CHECK(std::any_of(box.begin(), box.end(), [&](const Vec3f& b) { return (held[k] - b).norm() < 1e-6f; }));
  }
  MotionConfig cfg = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  cfg.slider_box_axes = true;
  const MotionFit pitched = fit_motion(s.syn.joints, s.groups, cfg)[0];
  CHECK(test::axis_error_deg(pitched.axis, s.syn.axis) > 5.0f);
  cfg.slider_ybox_axes = true;
  REQUIRE(motion_inits(j, cfg).size() == 5);
  const MotionFit f = fit_motion(s.syn.joints, s.groups, cfg)[0];
  report("slider ybox axes", f, s.syn);
  REQUIRE(f.run_loss.size() == 5);
  CHECK(f.init < 3);
  CHECK(test::axis_error_deg(f.axis, s.syn.axis) < 0.5f);
  CHECK(f.group_loss < pitched.group_loss);
  CHECK(value_error(f, s.syn) < 0.01f);
}

// slider_distinct_degrees: a minimum-volume box axis joins the held directions only when it is
// pitched more than the tolerance from every Y-aligned box axis.
TEST_CASE("motion inits: pitched box axes are held only beyond slider_distinct_degrees") {
  const Case s = make_case(false, 128);
  MotionJoint j = s.syn.joints[0];
  MotionConfig cfg = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  cfg.slider_box_axes = cfg.slider_ybox_axes = true;
  for (const double pitch : {6.0, 24.0}) {
    j.moving_box.R = Eigen::AngleAxisf(float(pitch * M_PI / 180), Vec3f::UnitX()).toRotationMatrix() * j.moving_ybox.R;
    for (const double tol : {1.0, 5.0, 10.0, 30.0}) {
      CAPTURE(pitch);
      CAPTURE(tol);
      const size_t want = pitch > tol ? 5 : 3;  // the box's X axis is the upright box's
      CHECK(slider_held_axes(j, true, tol).size() == want);
      cfg.slider_distinct_degrees = tol;
      CHECK(motion_inits(j, cfg).size() == want);
    }
  }
  CHECK(slider_held_axes(j, true, 90.0).size() == 3);
}

// slider_clearance: with the blocked shares measured, only the axes within clearance_ratio
// (least + clearance_floor) are tried.
TEST_CASE("motion inits: slider_clearance keeps only the axes the part can slide along") {
  const Case s = make_case(false, 128);
  MotionConfig cfg = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  cfg.slider_box_axes = true;
  MotionJoint j = s.syn.joints[0];
  const auto all = motion_inits(j, cfg);
  REQUIRE(all.size() == 3);
  cfg.slider_clearance = true;
  CHECK(motion_inits(j, cfg).size() == 3);  // not measured: every axis
  j.axis_blocked = {0.5f, 0.0f, 0.4f};      // bound 2 (0 + 0.01) = 0.02
  auto kept = motion_inits(j, cfg);
  REQUIRE(kept.size() == 1);
  CHECK((kept[0].axis - all[1].axis).norm() < 1e-6f);
  j.axis_blocked = {0.0f, 0.015f, 0.2f};
  CHECK(motion_inits(j, cfg).size() == 2);
  j.axis_blocked = {0.3f, 0.25f, 0.6f};  // bound 0.52: a part that meets something every way
  CHECK(motion_inits(j, cfg).size() == 2);
}

// hinge_box_axes: every run keeps its initial axis; the door's vertical hinge is among them
// and wins, with the pivot still optimised onto the hinge line.
TEST_CASE("motion fit: hinge axes held at the moving part's box axes") {
  const Case c = make_case(true, 384);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast);
  cfg.hinge_box_axes = true;
  const auto inits = motion_inits(c.syn.joints[0], cfg);
  const MotionFit f = fit_motion(c.syn.joints, c.groups, cfg)[0];
  report("hinge box axes", f, c.syn);
  REQUIRE(f.init >= 0);
  CHECK((f.axis - inits[size_t(f.init)].axis.normalized()).norm() < 1e-6f);  // held
  CHECK(test::axis_error_deg(f.axis, c.syn.axis) < 0.5f);
  CHECK(test::line_distance(f.pivot, c.syn.pivot, c.syn.axis) / c.syn.diag < 0.05f);
}

// prune_epochs (off by default): after 100 coarse epochs only the best 9 of the 30 hinge runs
// go on; the coarse pair-epochs are exactly those of that schedule (no coarse continuation
// here: epochs = coarse_epochs + full_epochs), and the fit is the one of the whole coarse
// phase.
TEST_CASE("motion fit: hinge, pruning after prune_epochs keeps the whole coarse phase's answer") {
  const Case c = make_case(true, 384);
  MotionConfig whole = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast);
  REQUIRE(whole.prune_epochs == 0);
  whole.epochs = whole.coarse_epochs + whole.full_epochs;
  MotionConfig cfg = whole;
  cfg.prune_epochs = 100, cfg.prune_keep = 9;
  REQUIRE(cfg.prune_epochs < cfg.coarse_epochs);
  MotionStats ps, ws;
  const MotionFit p = fit_motion(c.syn.joints, c.groups, cfg, &ps)[0];
  const MotionFit w = fit_motion(c.syn.joints, c.groups, whole, &ws)[0];
  report("hinge, pruned at prune_epochs", p, c.syn);
  report("hinge, whole coarse phase", w, c.syn);
  const int64_t k = int64_t(c.groups[0].targets.size()), runs = int64_t(p.run_loss.size());
  REQUIRE(runs == 30);
  CHECK(ps.coarse_pair_epochs ==
        (runs * cfg.prune_epochs + int64_t(cfg.prune_keep) * (cfg.coarse_epochs - cfg.prune_epochs)) * k);
  CHECK(ws.coarse_pair_epochs == runs * cfg.coarse_epochs * k);
  CHECK(std::count(p.run_pruned.begin(), p.run_pruned.end(), char(0)) == cfg.keep_inits);
  CHECK(p.init == w.init);
  CHECK(p.prealign_option == w.prealign_option);
  CHECK(test::axis_error_deg(p.axis, w.axis) < 0.5f);
  CHECK(p.group_loss == doctest::Approx(w.group_loss).epsilon(0.01));
}

// The paper profile's full schedule (30 runs x 800 epochs) against fast (coarse phase on 256
// points, best 3 inits kept, early stop): same snapped axis, pivot and loss.
TEST_CASE("motion fit: hinge, fast profile reaches the paper profile's answer") {
  const Case c = make_case(true, 512);
  MotionStats ps, fstats;
  const MotionFit p = fit_motion(c.syn.joints, c.groups, MotionConfig::make(MotionType::kRotation), &ps)[0];
  const MotionFit f =
      fit_motion(c.syn.joints, c.groups, MotionConfig::make(MotionType::kRotation, MotionProfile::Fast), &fstats)[0];
  report("hinge paper", p, c.syn);
  report("hinge fast", f, c.syn);
  MESSAGE("pair-epochs: paper " << ps.pair_epochs << ", fast " << fstats.pair_epochs << " + "
                                << fstats.coarse_pair_epochs << " coarse");
  REQUIRE(p.run_loss.size() == 30);
  CHECK(f.axis_snapped == p.axis_snapped);
  CHECK(test::axis_error_deg(f.axis, p.axis) < 1.0f);
  CHECK(test::line_distance(f.pivot, p.pivot, p.axis) < 0.02f * c.syn.diag);
  CHECK(test::line_distance(p.pivot, c.syn.pivot, c.syn.axis) < 0.02f * c.syn.diag);
  CHECK(value_error(f, c.syn) < 0.07f);
  CHECK(f.group_loss == doctest::Approx(p.group_loss).epsilon(0.02));
  CHECK(fstats.pair_epochs < ps.pair_epochs / 4);
}

TEST_CASE("motion fit: select_pairs chooses runs by the mean of their m smallest pair losses") {
  const Case c = make_case(true, 256);
  MotionConfig base = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast);
  base.epochs = base.coarse_epochs + base.full_epochs;
  REQUIRE(base.select_pairs == 0);
  const int k = int(c.groups[0].targets.size());
  REQUIRE(k >= 3);
  MotionConfig all = base, two = base;
  all.select_pairs = k;  // m >= k: every target, E_g itself
  two.select_pairs = 2;
  const MotionFit f0 = fit_motion(c.syn.joints, c.groups, base)[0];
  const MotionFit fk = fit_motion(c.syn.joints, c.groups, all)[0];
  const MotionFit f2 = fit_motion(c.syn.joints, c.groups, two)[0];
  CHECK(fk.run_score == f0.run_loss);
  CHECK(f0.run_score == f0.run_loss);
  CHECK(fk.init == f0.init);
  CHECK(fk.pair_loss == f0.pair_loss);
  // the winner's score is the mean of its own two smallest pair losses, the least of the kept runs
  std::vector<float> l = f2.pair_loss;
  std::sort(l.begin(), l.end());
  const int n_opt = int(f2.run_score.size()) / 2;  // runs in (option, init) order
  const size_t won = size_t((f2.prealign_option - 1) * n_opt + f2.init);
  REQUIRE(won < f2.run_score.size());
  CHECK(f2.run_score[won] == (double(l[0]) + double(l[1])) / 2);
  for (size_t i = 0; i < f2.run_score.size(); ++i) {
    CAPTURE(i);
    CHECK(f2.run_score[i] <= f2.run_loss[i] * (1 + 1e-6));  // a mean of the smallest is no larger
    if (!f2.run_pruned[i]) CHECK(f2.run_score[won] <= f2.run_score[i]);
  }
  CHECK(std::count(f2.run_pruned.begin(), f2.run_pruned.end(), char(0)) == base.keep_inits);
}

TEST_CASE("motion fit: the wrong motion type fits measurably worse") {
  MotionConfig hc = MotionConfig::make(MotionType::kRotation);
  hc.hinge_pivots = 1, hc.prealign_option2 = false, hc.epochs = 500;
  MotionConfig sc = MotionConfig::make(MotionType::kTranslation);
  sc.epochs = 800;
  const Case s = make_case(false);
  const Case h = make_case(true);
  const double drawer_slider = fit_motion(s.syn.joints, s.groups, sc)[0].group_loss;
  const double drawer_hinge = fit_motion(s.syn.joints, s.groups, hc)[0].group_loss;
  const double door_hinge = fit_motion(h.syn.joints, h.groups, hc)[0].group_loss;
  const double door_slider = fit_motion(h.syn.joints, h.groups, sc)[0].group_loss;
  MESSAGE("drawer: slider " << drawer_slider << " hinge " << drawer_hinge << "; door: hinge " << door_hinge
                            << " slider " << door_slider);
  // measured 1.11x (drawer) and 1.63x (door): the local translation l lets a hinge imitate a
  // short slide at a small cost, so the drawer margin is the thin one
  CHECK(drawer_hinge > 1.05 * drawer_slider);
  CHECK(door_slider > 1.5 * door_hinge);
}

TEST_CASE("motion validation: a door hinged on the wrong edge loses with collision on") {
  // Same axis, pivot on the right edge instead of the left: the door then swings into the
  // cabinet (collision) and needs a large local translation to land on the targets.
  test::SynthOptions o;
  o.points = kPoints, o.jitter_rot = 0, o.jitter_t = 0, o.solid_base = true;
  const test::Synthetic s = test::make_synthetic(o);
  MotionGroup g;
  for (int i = 1; i < int(s.joints.size()); ++i) g.targets.push_back(i);
  const std::vector<MotionGroup> groups{g, g};
  const Vec3f wrong = s.pivot + Vec3f(0.5f, 0, 0);
  const std::vector<Vec3f> axes{Vec3f::UnitY(), Vec3f::UnitY()}, pivots{s.pivot, wrong};
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  cfg.validation_epochs = 500;
  const auto v = validate_motion(s.joints, groups, axes, pivots, cfg);
  auto mean = [](const std::vector<float>& e) {
    double m = 0;
    for (float x : e) m += x / e.size();
    return m;
  };
  MESSAGE("mean err: right edge " << mean(v[0].errors) << " wrong edge " << mean(v[1].errors));
  MESSAGE("mean |l_t|: right edge " << mean(v[0].local) << " wrong edge " << mean(v[1].local));
  // measured 25.6 vs 29.6 (err = 1000 L_st)
  CHECK(mean(v[1].errors) > 1.1 * mean(v[0].errors));
  // the wrong pivot leaves the door's displacement to l_t (measured 0.080 vs 0.263)
  REQUIRE(v[1].local.size() == g.targets.size());
  CHECK(mean(v[1].local) > 2.5 * mean(v[0].local));
}

TEST_CASE("motion fit: small-motion prior keeps a spinning roller from collapsing to zero") {
  // A roller (a long cylinder spinning about its own axis) sampled on an exact angular grid:
  // every target is the source itself, so zero motion fits exactly and reconstruction is
  // nearly flat in the angle (its ripple gradient, <= 4 r^2 (pi/n) / |z|^2 ~ 5e-4, is below the
  // prior's 0.001). With abs'(0) = 0 (G16) nothing moves q off exactly 0 here, so q starts at
  // lr, where Adam's first step would have put it on noisy targets. Without the prior the
  // ripple pulls q back to 0; with relu(pi - |q|) it grows towards pi.
  const float r = 0.04f, half = 0.4f;
  const int rings = 4, per_ring = 128;
  Points W(rings * per_ring, 3);
  for (int k = 0; k < rings; ++k)
    for (int j = 0; j < per_ring; ++j) {
      const float t = 2 * float(std::numbers::pi) * (float(j) + 0.25f * float(k)) / float(per_ring);
      W.row(k * per_ring + j) =
          Vec3f(r * std::cos(t), 0.5f + r * std::sin(t), -half + 2 * half * float(k) / float(rings - 1)).transpose();
    }
  std::vector<MotionJoint> joints;
  for (int i = 0; i < 3; ++i) joints.push_back(make_motion_joint(W, Points(0, 3)));
  std::vector<const MotionJoint*> tp{&joints[1], &joints[2]};
  for (bool small : {false, true}) {
    MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
    cfg.terms.small_motion = small;
    cfg.value_init = cfg.lr;
    cfg.epochs = 500;
    const MotionFit f = fit_motion_run(joints[0], tp, Vec3f::UnitZ(), Vec3f(0, 0.5f, 0), cfg);
    float mean_abs = 0;
    for (float q : f.values) mean_abs += std::abs(q) / float(f.values.size());
    MESSAGE("small-motion " << small << ": mean |q| " << mean_abs);
    if (small) CHECK(mean_abs > 1.5f);
    else CHECK(mean_abs < 0.01f);
  }
}

TEST_CASE("motion fit: identical results for 1 and 2 threads") {
  const Case c = make_case(true, 64);
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast);
  cfg.epochs = 300, cfg.coarse_points = 32, cfg.coarse_epochs = 60, cfg.min_epochs = 100;
  cfg.hinge_pivots = 2;
  const int saved = num_threads();
  set_num_threads(1);
  const MotionFit a = fit_motion(c.syn.joints, c.groups, cfg)[0];
  set_num_threads(2);
  const MotionFit b = fit_motion(c.syn.joints, c.groups, cfg)[0];
  set_num_threads(saved);
  CHECK(a.group_loss == b.group_loss);
  CHECK(a.axis == b.axis);
  CHECK(a.pivot == b.pivot);
  CHECK(a.values == b.values);
  CHECK(a.run_loss == b.run_loss);
}

TEST_CASE("motion validation: fixed axis and pivot give per-target values, errors and ranges") {
  test::SynthOptions o;
  o.points = kPoints, o.jitter_rot = 0, o.jitter_t = 0.0f;              // validation has no pre-alignment
  o.values = {-0.2f, -0.4f, -0.6f, -0.8f, -1.0f, -1.2f, -0.3f, -0.5f};  // 0 would be pushed off by L_small
  const test::Synthetic s = test::make_synthetic(o);
  MotionGroup g;
  for (int i = 1; i < int(s.joints.size()); ++i) g.targets.push_back(i);
  const std::vector<MotionGroup> groups{g};
  const std::vector<Vec3f> axes{Vec3f::UnitY()}, pivots{s.pivot};
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation);
  RangeConfig paper;  // the valid values alone span the range [C]
  paper.best_quarter = false, paper.extension = 0;
  const auto v = validate_motion(s.joints, groups, axes, pivots, cfg, paper)[0];
  float err = 0;
  for (size_t i = 0; i < o.values.size(); ++i) err = std::max(err, std::abs(v.values[i] - o.values[i]));
  MESSAGE("validation: max value err " << err << ", range [" << v.range.lo << ", " << v.range.hi << "], valid "
                                       << v.range.n_valid << ", bins " << v.range.n_bins << ", confidence "
                                       << v.range.confidence);
  CHECK(err < 0.03f);
  CHECK(v.range.n_valid == 8);
  CHECK(v.range.lo == doctest::Approx(v.values[5]));
  CHECK(v.range.hi == 0);
  CHECK(v.range.confidence == doctest::Approx(2 * 8 + v.range.n_bins));
  // the right axis and pivot leave nothing to the local translation
  REQUIRE(v.local.size() == o.values.size());
  // beyond the targets' 3 % scale jitter (measured at most 0.032, the door's diagonal is 0.86)
  for (float l : v.local) CHECK(l < 0.05f);
  // the reconstruction is the error less the penalties, so never above it
  REQUIRE(v.reconstruction.size() == o.values.size());
  for (size_t i = 0; i < v.errors.size(); ++i) {
    CHECK(v.reconstruction[i] > 0);
    CHECK(v.reconstruction[i] <= v.errors[i]);
  }
}

TEST_CASE("motion validation: a hinge held on a drawer leaves the slide to the local translation") {
  // Validation records |l_t|, the displacement the joint's own motion did not explain: a slider
  // along the runners needs none, a hinge about +Y through the drawer needs the whole pull.
  test::SynthOptions o;
  o.hinge = false, o.points = kPoints, o.jitter_rot = 0, o.jitter_t = 0;
  o.values = {0.1f, 0.15f, 0.2f, 0.25f, 0.3f};
  const test::Synthetic s = test::make_synthetic(o);
  MotionGroup g;
  for (int i = 1; i < int(s.joints.size()); ++i) g.targets.push_back(i);
  const std::vector<MotionGroup> groups{g};
  MotionConfig sc = MotionConfig::make(MotionType::kTranslation), hc = MotionConfig::make(MotionType::kRotation);
  sc.validation_epochs = hc.validation_epochs = 500;
  const auto vs = validate_motion(s.joints, groups, std::vector<Vec3f>{s.axis}, std::vector<Vec3f>{s.pivot}, sc)[0];
  const auto vh =
      validate_motion(s.joints, groups, std::vector<Vec3f>{Vec3f::UnitY()}, std::vector<Vec3f>{s.pivot}, hc)[0];
  REQUIRE(vs.local.size() == o.values.size());
  REQUIRE(vh.local.size() == o.values.size());
  for (size_t i = 0; i < o.values.size(); ++i) {
    CAPTURE(i);
    MESSAGE("pull " << o.values[i] << ": slider |l| " << vs.local[i] << ", hinge |l| " << vh.local[i]);
    CHECK(vs.local[i] < 0.02f);
    CHECK(vh.local[i] > 0.5f * o.values[i]);
  }
}

TEST_CASE("motion validation: with per-pair stops each target's pair runs as it would alone") {
  // Axis and pivot are held in validation, so a pair's parameters reach no other pair: stopped
  // on its own losses, each pair follows the path of a validation against that target alone
  // (up to Adam's epsilon, which sees the 1/k gradient scale: eps_scale = k there).
  test::SynthOptions o;
  o.points = kPoints, o.jitter_rot = 0, o.jitter_t = 0.0f;
  o.values = {-0.2f, -0.4f, -0.6f, -0.8f, -1.0f, -1.2f, -0.3f, -0.5f};
  const test::Synthetic s = test::make_synthetic(o);
  MotionGroup g;
  for (int i = 1; i < int(s.joints.size()); ++i) g.targets.push_back(i);
  const std::vector<Vec3f> axes{Vec3f::UnitY()}, pivots{s.pivot};
  MotionConfig cfg = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast);
  REQUIRE(cfg.validation_pair_stop);
  const auto both = validate_motion(s.joints, std::vector<MotionGroup>{g}, axes, pivots, cfg)[0];
  MotionConfig whole = cfg;
  whole.validation_pair_stop = false;
  const auto together = validate_motion(s.joints, std::vector<MotionGroup>{g}, axes, pivots, whole)[0];
  MotionConfig one = whole;
  one.eps_scale = double(g.targets.size());
  float off_alone = 0, off_together = 0;
  for (size_t i = 0; i < g.targets.size(); ++i) {
    const MotionGroup gi{g.source, {g.targets[i]}};
    const auto alone = validate_motion(s.joints, std::vector<MotionGroup>{gi}, axes, pivots, one)[0];
    off_alone = std::max(off_alone, std::abs(alone.values[0] - both.values[i]));
    off_alone = std::max(off_alone, std::abs(alone.errors[0] - both.errors[i]) / 1000);
    off_together = std::max(off_together, std::abs(alone.values[0] - together.values[i]));
  }
  MESSAGE("per-pair stops against each target alone: " << off_alone << ", one stop for all: " << off_together);
  CHECK(off_alone < 1e-5f);
}

TEST_CASE("motion validation: a group's answer does not depend on the groups validated beside it") {
  // ukmd-run reuses an earlier iteration's validation of the same motion (same axis bits, and
  // pivot for a hinge) instead of validating it again in another batch: the same bits.
  for (const bool hinge : {true, false}) {
    test::SynthOptions o;
    o.hinge = hinge, o.points = kPoints;
    const test::Synthetic s = test::make_synthetic(o);
    const int n = int(s.joints.size());
    MotionGroup a{0, {}}, b{1, {}};
    for (int i = 0; i < n; ++i) {
      if (i != 0) a.targets.push_back(i);
      if (i != 1) b.targets.push_back(i);
    }
    const MotionConfig cfg =
        MotionConfig::make(hinge ? MotionType::kRotation : MotionType::kTranslation, MotionProfile::Fast);
    const Vec3f axis_a = s.axis, axis_b = (s.axis + Vec3f(0.05f, 0, 0.02f)).normalized();
    const auto both = validate_motion(s.joints, std::vector<MotionGroup>{a, b}, std::vector<Vec3f>{axis_a, axis_b},
                                      std::vector<Vec3f>{s.pivot, s.pivot}, cfg);
    const auto alone = validate_motion(s.joints, std::vector<MotionGroup>{b}, std::vector<Vec3f>{axis_b},
                                       std::vector<Vec3f>{s.pivot}, cfg);
    CAPTURE(hinge);
    CHECK(both[1].values == alone[0].values);
    CHECK(both[1].errors == alone[0].errors);
    CHECK(both[1].local == alone[0].local);
    CHECK(both[1].reconstruction == alone[0].reconstruction);
  }
}
