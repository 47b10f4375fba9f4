// export_run on a tiny synthetic ukmd-run output: URDFs (check_urdf when on PATH; a free hinge as
// a continuous joint), mobility_v2.json round trip through parse_mobility, deterministic PNGs, a self-contained report.html.
#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <iterator>
#include <map>
#include <numbers>

#include "pipeline/dataset_fixtures.h"
#include "ukmd/engine/file.h"
#include "ukmd/pipeline/output/export.h"
#include "ukmd/pipeline/output/shape_result.h"
#include "ukmd/pipeline/run/run.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd;
using namespace ukmd::pipeline;
using ukmd::pipeline::testing::TempDir;
namespace fs = std::filesystem;

namespace {

RunConfig tiny_export_config() { return testing::tiny_run_config(5); }

std::map<std::string, std::string> pngs(const fs::path& dir) {
  std::map<std::string, std::string> m;
  for (const auto& e : fs::directory_iterator(dir)) m[e.path().filename().string()] = read_text_file(e.path());
  return m;
}

}  // namespace

TEST_CASE("export_run: URDF, mobility round trip, deterministic PNGs, offline report") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kLaptop, 3, 7, tmp.path / "data");
  const fs::path out = tmp.path / "run";
  REQUIRE(run_category(tmp.path / "data" / "Laptop", out, tiny_export_config()).completed);
  // One hinge made free, as resolve makes a part that turns about its symmetry axis: a
  // continuous joint in the URDF, noLimit in mobility_v2.json.
  std::string free_id;
  for (const auto& e : fs::directory_iterator(out / "shapes")) {
    nlohmann::json doc = nlohmann::json::parse(read_text_file(e.path()));
    for (auto& p : doc["parts"])
      if (p["type"] == "hinge") {
        p["range"] = {-2 * std::numbers::pi, 2 * std::numbers::pi};
        free_id = doc["shape_id"];
        break;
      }
    if (!free_id.empty()) {
      write_file_durable(e.path(), doc.dump());
      break;
    }
  }
  REQUIRE_FALSE(free_id.empty());

  ExportOptions opt;
  opt.image_size = 64;
  opt.frame_size = 48;
  opt.frames = 3;
  opt.samples_per_side = 1;
  opt.gt_files = true;
  const ExportSummary s = export_run(out, opt);
  const int n = int(std::distance(fs::directory_iterator(out / "shapes"), fs::directory_iterator()));
  CHECK(n >= 1);
  CHECK(s.shapes == n);
  CHECK(s.has_gt);
  CHECK(s.urdf_files == 2 * n);  // prediction + ground truth
  CHECK(s.mobility_files == 2 * n);

  const bool have_check = std::system("command -v check_urdf >/dev/null 2>&1") == 0;
  if (!have_check) MESSAGE("skipped: check_urdf not on PATH (Debian liburdfdom-tools)");
  int moving = 0;
  for (const auto& e : fs::directory_iterator(out / "shapes")) {
    const nlohmann::json doc = nlohmann::json::parse(read_text_file(e.path()));
    const std::string id = doc["shape_id"];
    for (const char* base : {"export", "export/gt"}) {
      const fs::path u = out / base / "urdf" / id / (id + ".urdf");
      REQUIRE(fs::exists(u));
      if (have_check) CHECK(std::system(("check_urdf '" + u.string() + "' >/dev/null 2>&1").c_str()) == 0);
    }
    const bool continuous =
        read_text_file(out / "export" / "urdf" / id / (id + ".urdf")).find("\"continuous\"") != std::string::npos;
    CHECK(continuous == (id == free_id));
    // Mobility round trip: one entry per predicted part, in order, giving back the prediction.
    const fs::path mf = out / "export" / "mobility" / id / "mobility_v2.json";
    const std::vector<MobilityEntry> entries = parse_mobility(read_text_file(mf), mf.string());
    REQUIRE(entries.size() == doc["parts"].size());
    for (size_t i = 0; i < entries.size(); ++i) {
      const auto& p = doc["parts"][i];
      const GroundTruth& g = entries[i].gt;
      const std::string t = p["type"];
      CAPTURE(id);
      CAPTURE(i);
      CHECK(std::string(motion_name(g.type)) == t);
      if (!g.movable()) continue;
      ++moving;
      for (int k = 0; k < 3; ++k) CHECK(g.axis[k] == doctest::Approx(p["axis"][k].get<double>()).epsilon(1e-5));
      if (t == "hinge")
        for (int k = 0; k < 3; ++k) CHECK(g.center[k] == doctest::Approx(p["origin"][k].get<double>()).epsilon(1e-5));
      CHECK(g.no_limit == turns_freely(g.type, p["range"][0], p["range"][1]));
      CHECK(g.min == doctest::Approx(p["range"][0].get<double>()).epsilon(1e-5));
      CHECK(g.max == doctest::Approx(p["range"][1].get<double>()).epsilon(1e-5));
      CHECK(fs::exists(out / "export" / "png" / (id + "_m" + std::to_string(p["mobility_index"].get<int>()) + ".png")));
    }
    CHECK(fs::exists(out / "export" / "png" / (id + ".png")));
  }
  CHECK(moving > 0);
  CHECK(fs::exists(out / "export" / "png" / "contact_sheet.png"));
  CHECK(s.pngs == int(pngs(out / "export" / "png").size()));

  // Pictures are deterministic: a second export gives the same bytes.
  const auto first = pngs(out / "export" / "png");
  ExportOptions only_png = opt;
  only_png.urdf = only_png.mobility = only_png.report = false;
  export_run(out, only_png);
  CHECK(pngs(out / "export" / "png") == first);

  const std::string html = read_text_file(out / "report.html");
  CHECK(html.find("<table class=\"eval\">") != std::string::npos);
  CHECK(html.find("test_corrected") != std::string::npos);
  CHECK(html.find("src=\"data:image/png;base64,iVBORw0KGgo") != std::string::npos);
  CHECK(html.find("http") == std::string::npos);
  CHECK(html.find("src=\"") != std::string::npos);
}

// A damaged or axis-less shape file is refused with its name before anything is written.
TEST_CASE("export_run: a bad shape file names itself and leaves no partial export") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kLaptop, 3, 7, tmp.path / "data");
  const fs::path out = tmp.path / "run";
  REQUIRE(run_category(tmp.path / "data" / "Laptop", out, tiny_export_config()).completed);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(out / "shapes")) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  REQUIRE_FALSE(files.empty());
  const fs::path f = files.back();  // the last read: any others would already be written
  const std::string text = read_text_file(f);
  ExportOptions opt;
  opt.png = opt.report = false;
  write_file_durable(f, text.substr(0, text.size() / 2));
  CHECK_THROWS_WITH_AS(export_run(out, opt), doctest::Contains(f.filename().string().c_str()), InputError);
  CHECK_FALSE(fs::exists(out / "export"));
  nlohmann::json doc = nlohmann::json::parse(text);
  for (auto& p : doc["parts"]) p["type"] = "slider", p["axis"] = {0.0, 0.0, 0.0};
  write_file_durable(f, doc.dump());
  CHECK_THROWS_WITH_AS(export_run(out, opt), doctest::Contains("zero length"), InputError);
  CHECK_FALSE(fs::exists(out / "export"));
  write_file_durable(f, text);
  CHECK(export_run(out, opt).shapes == int(files.size()));
}

TEST_CASE("export: base64 and a folder without a run") {
  CHECK(base64("") == "");
  CHECK(base64("f") == "Zg==");
  CHECK(base64("fo") == "Zm8=");
  CHECK(base64("foo") == "Zm9v");
  CHECK(base64("foobar") == "Zm9vYmFy");
  TempDir tmp;
  CHECK_THROWS_AS(export_run(tmp.path), InputError);
}
