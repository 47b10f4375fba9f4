#include <doctest/doctest.h>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"

using namespace ukmd;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;

namespace {
using test::rand_input;

Mat3T<double> frame() { return rodrigues<double>(Vec3T<double>(0.3, -1.0, 0.4), 0.7); }

// inputs: points, axis, pivot, amount, centre, extents
std::vector<ad::GradInput> box_inputs(uint64_t s, double spread) {
  return {rand_input({24, 3}, s, -spread, spread), rand_input({3}, s + 1, 0.3, 1.0),
          rand_input({3}, s + 2, -0.2, 0.2),       rand_input({}, s + 3, 0.4, 1.2),
          rand_input({3}, s + 4, -0.1, 0.1),       rand_input({3}, s + 5, 0.25, 0.45)};
}

UKMD_GRAD_CASE(
    "swept_collision hinge",
    [](Tape<double>&, Args x) {
      return ad::swept_collision(x[0], x[1], x[2], x[3], x[4], x[5], frame(), MotionType::kRotation);
    },
    box_inputs(601, 0.4));
UKMD_GRAD_CASE(
    "swept_collision slider",
    [](Tape<double>&, Args x) {
      return ad::swept_collision(x[0], x[1], x[2], x[3], x[4], x[5], frame(), MotionType::kTranslation);
    },
    box_inputs(611, 0.4));
UKMD_GRAD_CASE(
    "swept_box_detach slider",
    [](Tape<double>&, Args x) {
      return ad::swept_box_detach(x[0], x[1], x[2], x[3], x[4], x[5], frame(), MotionType::kTranslation);
    },
    box_inputs(621, 1.2));
UKMD_GRAD_CASE("swept_contact_detach hinge",
               [](Tape<double>&, Args x) { return ad::swept_contact_detach(x[0], x[1], x[2], x[3], x[4]); },
               {rand_input({14, 3}, 631, -0.5, 0.5), rand_input({12, 3}, 632, -0.3, 0.7),
                rand_input({3}, 633, 0.3, 1.0), rand_input({3}, 634, -0.2, 0.2), rand_input({}, 635, 0.4, 1.2)});
}  // namespace

TEST_CASE("swept_collision op equals the engine term") {
  const auto in = box_inputs(641, 0.4);
  Tape<double> t;
  std::vector<Var<double>> v;
  for (const auto& i : in) v.push_back(t.leaf(i.shape, i.value.data()));
  const Var<double> c = ad::swept_collision(v[0], v[1], v[2], v[3], v[4], v[5], frame(), MotionType::kRotation);
  const PointsT<double> X = Eigen::Map<const PointsT<double>>(in[0].value.data(), 24, 3);
  const OrientedBox<double> box(frame(), Vec3T<double>(in[4].value.data()), Vec3T<double>(in[5].value.data()));
  const BoxMotion<double> m{MotionType::kRotation, Vec3T<double>(in[1].value.data()), Vec3T<double>(in[2].value.data()),
                            in[3].value[0]};
  CHECK(c.item() == doctest::Approx(swept_collision<double>(X, box, m, {})).epsilon(1e-14));
}
