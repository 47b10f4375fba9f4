// shapes/<id>.json: what the writer writes, the reader reads back exactly; what is not a shape
// result is refused naming the file.
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>
#include <numbers>

#include "ukmd/engine/check.h"
#include "ukmd/pipeline/output/shape_result.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

ShapeResult two_parts() {
  ShapeResult s{"7119", "Laptop", 0.25, {}};
  PartResult lid;
  lid.mobility_index = 1, lid.filtered_index = 0, lid.name = "screen";
  lid.type = lid.motion = MotionType::kRotation;
  lid.axis = {0.1, 0.2, 0.97467943448089633}, lid.origin = {0.5, -0.25, 1.0 / 3.0};
  lid.origin_used = true, lid.frame_axis = true, lid.off_face = true, lid.sideways_turn = true, lid.lo = -1.5,
  lid.hi = 0.125;
  lid.moving_group = {1}, lid.base = {0};
  lid.confidence = {40, 12, 0.75, 3, 1};
  lid.trust = {0.8, 1, 0.5, 0.9};
  lid.chosen_rotation = 2, lid.chosen_translation = 1, lid.group = {0, 3, 4};
  lid.n_valid = 12, lid.n_bins = 9, lid.sigma = 0.2, lid.part_diag = 1.7, lid.pose_offset = 0.1;
  lid.gt = {MotionType::kRotation, {0, 0, 1}, {0.5, -0.25, 0.3}, 0, 2, -0.1, 1.9};
  lid.blocked = {0.0, 0.625};
  PartResult base;
  base.mobility_index = 0, base.filtered_index = 1, base.root = true, base.name = "base";
  base.motion = MotionType::kTranslation, base.axis = {1, 0, 0};
  s.parts = {lid, base};
  return s;
}

}  // namespace

TEST_CASE("shape result: written and read back field for field") {
  const ShapeResult a = two_parts();
  const ShapeResult b = parse_shape_result(shape_result_json(a), "7119.json");
  CHECK(shape_result_json(b) == shape_result_json(a));
  REQUIRE(b.parts.size() == 2);
  const PartResult& p = b.parts[0];
  CHECK(b.shape_id == "7119");
  CHECK(b.up_rotation == 0.25);
  CHECK(p.type == MotionType::kRotation);
  CHECK(p.axis == a.parts[0].axis);  // doubles survive bit for bit
  CHECK(p.origin == a.parts[0].origin);
  CHECK(p.frame_axis);
  CHECK_FALSE(b.parts[1].frame_axis);
  CHECK(p.off_face);
  CHECK_FALSE(b.parts[1].off_face);
  CHECK(p.sideways_turn);
  CHECK_FALSE(b.parts[1].sideways_turn);
  CHECK(p.trust_value() == 0.8);
  CHECK(p.gt.rebased_hi == 1.9);
  CHECK(p.blocked.has_value());
  CHECK(b.parts[1].type == MotionType::kStatic);
  CHECK_FALSE(b.parts[1].blocked.has_value());
  CHECK_FALSE(b.parts[1].trust.has_value());
  CHECK(b.parts[1].root);
}

TEST_CASE("turns_freely: a hinge range of two whole turns, as read back from float") {
  const double two_pi = 2 * std::numbers::pi;
  CHECK(turns_freely(MotionType::kRotation, -two_pi, two_pi));
  CHECK(turns_freely(MotionType::kRotation, double(float(-two_pi)), double(float(two_pi))));
  CHECK(turns_freely(MotionType::kRotation, -0.5, 4 * std::numbers::pi - 0.5));  // rebased
  CHECK_FALSE(turns_freely(MotionType::kRotation, -two_pi, two_pi - 0.01));
  CHECK_FALSE(turns_freely(MotionType::kTranslation, -two_pi, two_pi));  // lengths
}

TEST_CASE("shape result: what is not one is refused, naming the file") {
  const nlohmann::json good = nlohmann::json::parse(shape_result_json(two_parts()));
  const auto refused = [](const std::string& text, const char* what) {
    CAPTURE(text);
    std::string message;
    try {
      parse_shape_result(text, "dir/7119.json");
    } catch (const InputError& e) {
      message = e.what();
    }
    CHECK(message.find("dir/7119.json") != std::string::npos);
    CHECK(message.find(what) != std::string::npos);
  };
  refused(good.dump().substr(0, 100), "malformed");
  refused("[]", "malformed");
  nlohmann::json j = good;
  j["parts"][0].erase("axis");
  refused(j.dump(), "axis");
  j = good;
  j["parts"][0]["type"] = "screw";
  refused(j.dump(), "screw");
  j = good;
  j["parts"][0]["axis"] = {0, 0};
  refused(j.dump(), "3-vector");
  j = good;
  j["parts"][0]["axis"] = {0, 0, 0};
  refused(j.dump(), "zero length");
  j = good;
  j["parts"][0]["range"] = {0, "up"};
  refused(j.dump(), "malformed");
  j = good;
  j["parts"][1]["axis"] = {0, 0, 0};  // a static part needs no axis
  CHECK_NOTHROW(parse_shape_result(j.dump(), "7119.json"));
}
