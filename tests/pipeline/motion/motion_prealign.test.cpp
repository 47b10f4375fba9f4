// Target pre-alignment through PreAlignCache: a pair taken from the cache has the bits a fresh
// computation gives, only the pairs the cache lacks are computed, and a fit through a cache
// that earlier calls filled is the fit without one.
#include <doctest/doctest.h>

#include <cstring>

#include "pipeline/motion_fixture.h"
#include "ukmd/pipeline/motion/motion.h"
#include "ukmd/pipeline/motion/motion_prealign.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

bool same_bits(const PreAlign& a, const PreAlign& b) {
  return std::memcmp(&a.phi, &b.phi, sizeof(float)) == 0 &&
         std::memcmp(a.v.data(), b.v.data(), 3 * sizeof(float)) == 0 &&
         std::memcmp(&a.loss, &b.loss, sizeof(float)) == 0 && a.steps == b.steps;
}

test::Synthetic door() {
  test::SynthOptions o;
  o.points = 256;
  return test::make_synthetic(o);
}

}  // namespace

TEST_CASE("prealign cache: cached pairs have the bits of a fresh computation, only new pairs are computed") {
  const test::Synthetic s = door();
  REQUIRE(s.joints.size() >= 5);
  PreAlignConfig cfg = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast).prealign;
  const std::vector<const MotionJoint*> all{&s.joints[1], &s.joints[2], &s.joints[3], &s.joints[4]};
  const std::vector<int32_t> ids{1, 2, 3, 4};
  for (int option : {1, 2}) {
    CAPTURE(option);
    const std::vector<PreAlign> fresh = prealign_targets(s.joints[0], all, option, cfg);
    PreAlignCache cache;
    int64_t steps_first = 0, steps_second = 0;
    // first the middle two, then all four: the second call computes only targets 1 and 4
    const std::vector<const MotionJoint*> mid{all[1], all[2]};
    const std::vector<int32_t> mid_ids{2, 3};
    const auto a = prealign_targets_cached(s.joints[0], 0, mid, mid_ids, option, cfg, &cache, &steps_first);
    const auto b = prealign_targets_cached(s.joints[0], 0, all, ids, option, cfg, &cache, &steps_second);
    CHECK(cache.entries.size() == 4);
    CHECK(steps_first == fresh[1].steps + fresh[2].steps);
    CHECK(steps_second == fresh[0].steps + fresh[3].steps);
    for (size_t i = 0; i < all.size(); ++i) CHECK(same_bits(b[i], fresh[i]));
    CHECK(same_bits(a[0], fresh[1]));
    // another source index is another pair
    int64_t steps_other = 0;
    prealign_targets_cached(s.joints[0], 9, mid, mid_ids, option, cfg, &cache, &steps_other);
    CHECK(steps_other == steps_first);
    // another config bypasses the cache
    PreAlignConfig other = cfg;
    other.rel_tol *= 2;
    int64_t steps_bypass = 0;
    prealign_targets_cached(s.joints[0], 0, mid, mid_ids, option, other, &cache, &steps_bypass);
    CHECK(steps_bypass > 0);
    CHECK(cache.entries.size() == 6);
  }
}

TEST_CASE("prealign cache: a fit through a filled cache is the fit without one") {
  const test::Synthetic s = door();
  MotionGroup g;
  for (int i = 1; i < int(s.joints.size()); ++i) g.targets.push_back(i);
  const std::vector<MotionGroup> groups{g};
  MotionConfig hinge = MotionConfig::make(MotionType::kRotation, MotionProfile::Fast);
  MotionConfig slider = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  hinge.epochs = slider.epochs = 300;
  PreAlignCache cache;
  MotionStats with_h, with_s, without_s;
  const MotionFit h = fit_motion(s.joints, groups, hinge, &with_h, &cache)[0];
  const MotionFit cached = fit_motion(s.joints, groups, slider, &with_s, &cache)[0];
  const MotionFit plain = fit_motion(s.joints, groups, slider, &without_s)[0];
  CHECK(h.prealign.size() == g.targets.size());
  CHECK(with_h.prealign_steps > 0);
  CHECK(with_s.prealign_steps == 0);  // the hinge fit pre-aligned every option-1 pair
  CHECK(without_s.prealign_steps > 0);
  REQUIRE(cached.prealign.size() == plain.prealign.size());
  for (size_t i = 0; i < plain.prealign.size(); ++i) CHECK(same_bits(cached.prealign[i], plain.prealign[i]));
  CHECK(cached.group_loss == plain.group_loss);
  CHECK(cached.axis == plain.axis);
  CHECK(cached.values == plain.values);
}

TEST_CASE("prealign: a target turned and shifted is brought back, on plain and on space-ordered clouds") {
  for (int points : {256, 1024}) {  // 1024: both clouds of each term are kept in space order
    CAPTURE(points);
    test::SynthOptions o;
    o.points = points;
    const test::Synthetic s = test::make_synthetic(o);
    const MotionJoint& source = s.joints[0];
    PreAlign turn;
    turn.phi = 0.4f, turn.v = Vec3f(0.05f, 0.0f, -0.03f);
    const MotionJoint target = apply_prealign(source, turn);
    const PreAlignConfig cfg = MotionConfig::make(MotionType::kRotation, MotionProfile::Paper).prealign;
    const std::vector<const MotionJoint*> targets{&target};
    for (int option : {1, 2}) {
      CAPTURE(option);
      const PreAlign back = prealign_targets(source, targets, option, cfg)[0];
      CHECK(back.loss < 1e-4f);  // a wrong slot in the loss or its gradient leaves it far above
      const MotionJoint moved = apply_prealign(target, back);
      CHECK((moved.moving - source.moving).rowwise().norm().maxCoeff() < 5e-3f);
    }
  }
}
