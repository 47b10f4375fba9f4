// Hinge pivots from contact points: the spread across an axis, the centroid kept or refused, and
// the posed synthetic laptops, boxes and cabinets, whose hinged parts touch their base along
// the hinge; the contacts' line and the box axis it gives a hinge fitted across it.
#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include "pipeline/dataset_fixtures.h"
#include "ukmd/pipeline/load/dataset.h"
#include "ukmd/pipeline/load/synthetic.h"
#include "ukmd/pipeline/output/evaluate.h"
#include "ukmd/pipeline/resolve/contact_pivot.h"

using namespace ukmd;
using namespace ukmd::pipeline;
using ukmd::pipeline::testing::TempDir;

namespace {
// A joint whose moving cloud is `P`, every row a contact point, with the box of half-extents e.
Joint contact_joint(const Points& P, const Vec3f& e) {
  Joint j;
  j.mov_pc = P;
  j.mov_box.z = e;
  for (Eigen::Index i = 0; i < P.rows(); ++i) j.contact_mov.push_back(int32_t(i));
  return j;
}
// The hinge joints of 4 posed synthetic laptops, boxes and cabinets each, as the method loads them.
std::vector<Joint> posed_synthetic_hinges(const TempDir& tmp) {
  std::vector<Joint> out;
  for (const SynthCategory cat : {SynthCategory::kLaptop, SynthCategory::kBox, SynthCategory::kCabinet}) {
    write_synthetic_collection(cat, 4, 2, tmp.path);
    LoadConfig lc;
    lc.part_points = 512;
    const Dataset data = load_dataset(tmp.path / std::string(model_cat(cat)), lc);
    for (const Joint& j : data.joints)
      if (j.gt.type == MotionType::kRotation) out.push_back(j);
  }
  return out;
}
}  // namespace

TEST_CASE("contact pivot: spread across the axis, centroid kept along a hinge edge, refused across it") {
  Points edge(5, 3);  // the edge x = 0.4, z = -0.1 of a door, along +Y
  for (int i = 0; i < 5; ++i) edge.row(i) << 0.4f, -0.5f + 0.25f * float(i), -0.1f;
  CHECK(spread_across_axis(edge, Vec3f::UnitY()) == doctest::Approx(0.0).epsilon(1e-6));
  CHECK(spread_across_axis(edge, Vec3f(0, 3, 0)) == doctest::Approx(0.0).epsilon(1e-6));  // any length
  // across +X the points lie 0.5, 0.25, 0, 0.25, 0.5 from the line: RMS sqrt(0.125)
  CHECK(spread_across_axis(edge, Vec3f::UnitX()) == doctest::Approx(std::sqrt(0.125)).epsilon(1e-6));
  CHECK(spread_across_axis(edge.topRows(1), Vec3f::UnitX()) == 0.0);

  const Joint j = contact_joint(edge, Vec3f(0.4f, 0.5f, 0.02f));  // diagonal 2 |z| = 1.281
  const auto p = contact_pivot(j, Vec3f::UnitY(), 0.15);
  REQUIRE(p.has_value());
  CHECK((*p - Vec3f(0.4f, 0.0f, -0.1f)).norm() < 1e-6f);
  CHECK_FALSE(contact_pivot(j, Vec3f::UnitX(), 0.15).has_value());  // 0.354 > 0.15 x 1.281
  CHECK(contact_pivot(j, Vec3f::UnitX(), 0.3).has_value());
  Joint none = j;
  none.contact_mov.clear();
  CHECK_FALSE(contact_pivot(none, Vec3f::UnitY(), 0.15).has_value());
}

// Posed as the method loads them (pose level 5), the hinged parts of the synthetic categories
// touch their base along the hinge: the contact pivot lies on the ground-truth hinge line. A lid
// posed almost shut (0.04 rad) still touches its box along the far rim too: 10 % off.
TEST_CASE("contact pivot: on the hinge line of posed synthetic laptops, boxes and cabinets") {
  TempDir tmp;
  int hinges = 0, open = 0;
  for (const Joint& j : posed_synthetic_hinges(tmp)) {
    const auto p = contact_pivot(j, j.gt.axis.cast<float>(), 0.15);
    REQUIRE(p.has_value());
    ++hinges;
    const double diag = 2.0 * double(j.mov_box.z.norm());
    const double err = pivot_error_pct(p->cast<double>(), j.gt.center, j.gt.axis, diag);
    CAPTURE(j.shape_id);
    CAPTURE(j.gt.pose_offset);
    CHECK(err < 12.0);
    if (std::abs(j.gt.pose_offset) < 0.1) continue;
    ++open;
    CHECK(err < 5.0);
  }
  CHECK(hinges >= 12);
  CHECK(open >= 10);
}

TEST_CASE("contact line and contact axis: a hinge edge gives its box axis to a fit across it") {
  Points edge(40, 3);  // a hinge edge along the box's second axis, 2 mm thick
  const Mat3f R = Eigen::AngleAxisf(0.5f, Vec3f(0.2f, 1, 0.3f).normalized()).toRotationMatrix();
  for (int i = 0; i < 40; ++i)
    edge.row(i) = (R * Vec3f(0.002f * float(i % 2), -0.5f + float(i) / 39.0f, 0.002f * float(i % 3 == 0))).transpose();
  const ContactLine line = contact_line(edge);
  CHECK(line.elongation > 50);
  CHECK(std::abs(line.direction.dot(R.col(1))) > 0.9999f);
  Points patch(100, 3);  // a square patch: no line
  for (int i = 0; i < 100; ++i) patch.row(i) << float(i % 10) * 0.01f, 0.0f, float(i / 10) * 0.01f;
  CHECK(contact_line(patch).elongation < 1.1);
  CHECK(contact_line(patch.topRows(2)).elongation == 0.0);

  Joint j = contact_joint(edge, Vec3f(0.02f, 0.5f, 0.4f));
  j.mov_box.R = R;
  const auto a = contact_axis(j, R.col(2), 6.0);  // a fit about the door's width: across the edge
  REQUIRE(a.has_value());
  CHECK((*a - R.col(1)).norm() < 1e-6f);
  CHECK_FALSE(contact_axis(j, R.col(1), 6.0).has_value());                                   // along it: kept
  CHECK_FALSE(contact_axis(j, (R.col(1) + 0.5f * R.col(2)).normalized(), 6.0).has_value());  // 27 degrees: kept
  CHECK_FALSE(contact_axis(j, R.col(2), 0.0).has_value());                                   // off
  Joint flat = contact_joint(patch, Vec3f(0.05f, 0.01f, 0.05f));
  CHECK_FALSE(contact_axis(flat, Vec3f::UnitX(), 6.0).has_value());
}

// A right hinge is never overturned on the posed synthetic shapes; a fit about a box axis across
// the hinge gets the right one back wherever the contacts form a line.
TEST_CASE("contact axis: on posed synthetic laptops, boxes and cabinets") {
  TempDir tmp;
  int turned = 0;
  for (const Joint& j : posed_synthetic_hinges(tmp)) {
    const Vec3f g = j.gt.axis.cast<float>().normalized();
    CAPTURE(j.shape_id);
    CHECK_FALSE(contact_axis(j, g, 6.0).has_value());
    int across = 0;  // the box axis most nearly perpendicular to the hinge
    for (int k = 1; k < 3; ++k)
      if (std::abs(j.mov_box.R.col(k).dot(g)) < std::abs(j.mov_box.R.col(across).dot(g))) across = k;
    if (const auto a = contact_axis(j, j.mov_box.R.col(across), 6.0)) {
      ++turned;
      CHECK(axis_error_deg(a->cast<double>(), j.gt.axis) < 2.0);
    }
  }
  CHECK(turned >= 10);
}
