#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "ukmd/pipeline/load/drop_reason.h"
#include "ukmd/pipeline/load/mobility.h"

using namespace ukmd::pipeline;

namespace {
constexpr double kDeg = std::numbers::pi / 180.0;

DropReason skip_reason(const std::string& text, bool unknown_as_static = false) {
  try {
    (void)parse_mobility(text, "m.json", unknown_as_static);
  } catch (const ShapeSkipped& e) {
    return e.reason;
  }
  FAIL("no ShapeSkipped thrown");
  return DropReason::kInternalError;
}
}  // namespace

TEST_CASE("hinge limits follow the reference's floor-mod rule, including the 360 quirk") {
  bool wrapped = false;
  CHECK(hinge_limit_radians(130, &wrapped) == doctest::Approx(130 * kDeg));
  CHECK_FALSE(wrapped);
  CHECK(hinge_limit_radians(-30) == doctest::Approx(-30 * kDeg));
  CHECK(hinge_limit_radians(0) == 0.0);
  CHECK(hinge_limit_radians(360, &wrapped) == doctest::Approx(0.0));  // G30: +360 -> 0
  CHECK(wrapped);
  CHECK(hinge_limit_radians(-360) == doctest::Approx(0.0));
  CHECK(hinge_limit_radians(-382.32) == doctest::Approx(-22.32 * kDeg));
  CHECK(hinge_limit_radians(-848.88) == doctest::Approx(-128.88 * kDeg));
  CHECK(hinge_limit_radians(400) == doctest::Approx(40 * kDeg));
}

TEST_CASE("range_contains_rest rejects ranges entirely on one side of 0") {
  CHECK(range_contains_rest(0.0, 1.0));
  CHECK(range_contains_rest(-1.0, 0.005));
  CHECK_FALSE(range_contains_rest(0.02, 1.0));
  CHECK_FALSE(range_contains_rest(-1.0, -0.02));
}

TEST_CASE("parse_mobility maps joints and parses every limit form") {
  const std::string text = R"([
    {"id":0,"parent":-1,"joint":"heavy","name":"body","parts":[{"id":3,"name":"x","children":[]}],"jointData":{}},
    {"id":1,"parent":0,"joint":"hinge","name":"door","parts":[{"id":4},{"id":5}],
     "jointData":{"axis":{"origin":[1,2,3],"direction":[0,2,0]},"limit":{"a":0,"b":-162.5,"noLimit":false}}},
    {"id":2,"parent":0,"joint":"hinge","name":"wheel","parts":[{"id":6}],
     "jointData":{"axis":{"origin":[0,0,0],"direction":[1,0,0]},"limit":{"a":10,"b":20,"noLimit":true}}},
    {"id":3,"parent":0,"joint":"slider","name":"drawer","parts":[{"id":7}],
     "jointData":{"axis":{"origin":[0,0,0],"direction":[0,0,-1]},"limit":{"a":0.4,"b":"0","noLimit":false,
      "rotates":true,"noRotationLimit":false,"rotationLimit":0}}},
    {"id":4,"parent":0,"joint":"free","name":"thing","parts":[{"id":8}],
     "jointData":{"axis":{"origin":[0,0,0],"direction":[1,0,0]},"limit":{"a":0,"b":0,"noLimit":false}}}
  ])";
  const auto e = parse_mobility(text, "m.json");
  REQUIRE(e.size() == 5);
  CHECK(e[0].gt.type == MotionType::kStatic);
  CHECK(e[0].node_ids == std::vector<int32_t>{3});
  CHECK(e[1].gt.type == MotionType::kRotation);
  CHECK(e[1].node_ids == std::vector<int32_t>{4, 5});
  CHECK(e[1].gt.axis.isApprox(ukmd::Vec3d::UnitY()));
  CHECK(e[1].gt.center.isApprox(ukmd::Vec3d(1, 2, 3)));
  CHECK(e[1].gt.min == doctest::Approx(-162.5 * kDeg));
  CHECK(e[1].gt.max == 0.0);
  CHECK(e[2].gt.no_limit);
  CHECK(e[2].gt.min == doctest::Approx(-2 * std::numbers::pi));
  CHECK(e[2].gt.max == doctest::Approx(2 * std::numbers::pi));
  CHECK(e[3].gt.type == MotionType::kTranslation);
  CHECK(e[3].gt.screw);  // rotates: true -> still a pure slider (G29)
  CHECK(e[3].gt.min == 0.0);
  CHECK(e[3].gt.max == doctest::Approx(0.4));
  CHECK(e[3].gt.axis.isApprox(ukmd::Vec3d(0, 0, -1)));
  CHECK(e[4].gt.type == MotionType::kStatic);  // free with jointData: static, data ignored
  CHECK(e[4].joint == "free");
}

TEST_CASE("parse_mobility rejects bad input with the right reason") {
  CHECK(skip_reason("[{") == DropReason::kMalformedFile);
  // A number beyond double (found by fuzz_shape_json): the JSON library throws out_of_range,
  // not parse_error; it escaped as a crash.
  CHECK(skip_reason(R"([{"id":1e5555}])") == DropReason::kMalformedFile);
  CHECK_THROWS_AS(parse_result_objs(R"([{"id":0,"name":5e5555}])", "r.json"), ShapeSkipped);
  CHECK_THROWS_AS(parse_meta_category(R"({"model_cat":"Box","v":-1e999})", "meta.json"), ShapeSkipped);
  CHECK(skip_reason(R"({"a":1})") == DropReason::kMalformedFile);
  CHECK(skip_reason(R"([{"joint":"hinge","parts":[{"id":1}],"jointData":{}}])") == DropReason::kMalformedFile);
  CHECK(skip_reason(R"([{"joint":"hinge","parts":[{"id":1}],"jointData":{"axis":{"origin":[0,0,0],
      "direction":[0,0,0]},"limit":{"a":0,"b":1,"noLimit":false}}}])") == DropReason::kMalformedFile);
  CHECK(skip_reason(R"([{"joint":"slider","parts":[{"id":1}],"jointData":{"axis":{"origin":[0,0],
      "direction":[0,0,1]},"limit":{"a":0,"b":1}}}])") == DropReason::kMalformedFile);
  CHECK(skip_reason(R"([{"joint":"wobble","parts":[{"id":1}],"jointData":{}}])") == DropReason::kUnknownJointType);
  const auto e = parse_mobility(R"([{"joint":"wobble","parts":[{"id":1}],"jointData":{}}])", "m.json", true);
  CHECK(e.at(0).gt.type == MotionType::kStatic);
  // Integers beyond int32 are refused, not wrapped (4294967297 would read as 1).
  for (const char* text : {R"([{"id":4294967297,"joint":"free","parts":[{"id":1}],"jointData":{}}])",
                           R"([{"parent":-4294967297,"joint":"free","parts":[{"id":1}],"jointData":{}}])",
                           R"([{"joint":"free","parts":[{"id":4294967297}],"jointData":{}}])"}) {
    CAPTURE(text);
    CHECK(skip_reason(text) == DropReason::kMalformedFile);
  }
  CHECK(parse_mobility(R"([{"id":2147483647,"joint":"free","parts":[{"id":1}],"jointData":{}}])", "m.json").at(0).id ==
        2147483647);
  CHECK_THROWS_AS(parse_result_objs(R"([{"id":4294967297,"objs":["a"]}])", "r.json"), ShapeSkipped);
}

TEST_CASE("parse_result_objs collects objs over whole subtrees") {
  const std::string text = R"([{"id":0,"text":"Cab","children":[
      {"id":1,"children":[{"id":2,"objs":["a","b"]},{"id":3,"children":[{"id":4,"objs":["c"]}]}]},
      {"id":5,"objs":["d"]}]}])";
  const auto m = parse_result_objs(text, "r.json");
  CHECK(m.at(0) == std::vector<std::string>{"a", "b", "c", "d"});
  CHECK(m.at(1) == std::vector<std::string>{"a", "b", "c"});
  CHECK(m.at(3) == std::vector<std::string>{"c"});
  CHECK(m.at(5) == std::vector<std::string>{"d"});
  CHECK_THROWS_AS(parse_result_objs(R"([{"id":"x"}])", "r.json"), ShapeSkipped);
  CHECK(parse_meta_category(R"({"model_cat":"Laptop"})", "meta.json") == "Laptop");
  CHECK_THROWS_AS(parse_meta_category(R"({"cat":"Laptop"})", "meta.json"), ShapeSkipped);
}

TEST_CASE("drop reasons have stable, invertible strings") {
  CHECK(to_string(DropReason::kRangeExcludesRest) == "range_excludes_rest");
  CHECK(to_string(DropReason::kPartTooSmall) == "part_too_small");
  for (int i = 0; i < kNumDropReasons; ++i) {
    const auto r = static_cast<DropReason>(i);
    CHECK(drop_reason_from_string(to_string(r)) == r);
  }
  CHECK(is_part_drop(DropReason::kPartMultiComponent));
  CHECK_FALSE(is_part_drop(DropReason::kTooFewParts));
  CHECK_THROWS_AS(drop_reason_from_string("nope"), std::invalid_argument);
}
