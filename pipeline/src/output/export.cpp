#include "ukmd/pipeline/output/export.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "ukmd/engine/bvh.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/file.h"
#include "ukmd/engine/render.h"
#include "ukmd/pipeline/output/evaluate.h"
#include "ukmd/pipeline/run/run.h"
#include "ukmd/pipeline/output/shape_result.h"
#include "ukmd/pipeline/output/sim.h"
#include "ukmd/pipeline/output/urdf.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kPi = 3.14159265358979323846;

// One part of a shape: its loaded geometry and its predicted / ground-truth motion.
struct PartView {
  const Part* part = nullptr;
  int32_t mobility_index = -1;
  GroundTruth pred, gt;   // shape frame; ranges relative to the loaded pose
  double confidence = 0;  // the joint's confidence in its motion type
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string vec_str(const Vec3d& v, const char* f = "%.3f") {
  return "(" + fmt(f, v.x()) + ", " + fmt(f, v.y()) + ", " + fmt(f, v.z()) + ")";
}

std::string html_escape(std::string_view s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

Articulation articulation_of(const GroundTruth& m) {
  Articulation a;
  a.kind = m.type == MotionType::kTranslation ? Articulation::Kind::kTranslation : Articulation::Kind::kRotation;
  const Vec3d ax = m.axis.norm() > 0 ? m.axis.normalized() : Vec3d::UnitY();
  a.axis = ax.cast<float>();
  a.pivot = m.center.cast<float>();
  a.min = float(m.min);
  a.max = float(m.max);
  return a;
}

Aabb merge_box(const Aabb& a, const Aabb& b) { return {a.lo.cwiseMin(b.lo), a.hi.cwiseMax(b.hi)}; }

// The shape coloured by `motions` (pred or gt of each view), with every moving part's axis.
Image shape_picture(const EmbreeDevice& dev, const std::vector<PartView>& views, bool use_gt, const RenderOptions& ro) {
  std::vector<SceneMesh> scene;
  Aabb all{Vec3f::Constant(INFINITY), Vec3f::Constant(-INFINITY)};
  for (const PartView& v : views) all = merge_box(all, bounding_box(v.part->mesh));
  for (const PartView& v : views) {
    const GroundTruth& m = use_gt ? v.gt : v.pred;
    scene.push_back({v.part->mesh, m.movable() ? kColorMoving : kColorStatic});
  }
  for (const PartView& v : views) {
    const GroundTruth& m = use_gt ? v.gt : v.pred;
    if (!m.movable()) continue;
    const Articulation a = articulation_of(m);
    scene.push_back(axis_arrow(a, a.kind == Articulation::Kind::kRotation ? all : bounding_box(v.part->mesh)));
  }
  return render(dev, scene, ro);
}

Image strip_picture(const EmbreeDevice& dev, const std::vector<PartView>& views, size_t k, int frames,
                    const RenderOptions& ro) {
  std::vector<SceneMesh> fixed, moving;
  for (size_t i = 0; i < views.size(); ++i)
    (i == k ? moving : fixed).push_back({views[i].part->mesh, i == k ? kColorMoving : kColorStatic});
  return render_strip(dev, fixed, moving, articulation_of(views[k].pred), frames, ro);
}

KinPart kin_part(const PartView& v, bool use_gt) {
  KinPart p;
  p.name = v.part->name.empty() ? "part" : v.part->name;
  p.mesh = v.part->mesh;
  p.motion = use_gt ? v.gt : v.pred;
  if (p.motion.movable()) p.motion.axis = p.motion.axis.normalized();
  return p;
}

// mobility_v2.json entries for the kept parts: the original entry's id, parent, name and node
// ids, with the joint and limits of `use_gt ? gt : pred`.
std::vector<MobilityEntry> mobility_entries(const std::vector<PartView>& views,
                                            const std::vector<MobilityEntry>& original, bool use_gt) {
  std::vector<MobilityEntry> out;
  for (const PartView& v : views) {
    MobilityEntry e = original.at(size_t(v.mobility_index));
    e.gt = use_gt ? v.gt : v.pred;
    e.gt.pose_offset = 0;
    e.joint = std::string(motion_name(e.gt.type));
    if (!e.gt.movable()) e.gt.axis = e.gt.center = Vec3d::Zero();
    out.push_back(std::move(e));
  }
  return out;
}

// write_file_durable after creating the parent folder.
void put(const fs::path& path, std::string_view text) {
  fs::create_directories(path.parent_path());
  write_file_durable(path, text);
}

std::string png_bytes(const Image& img) {
  const std::vector<uint8_t> b = encode_png(img);
  return std::string(b.begin(), b.end());
}

std::string img_tag(const std::string& png, const std::string& alt) {
  return "<img alt=\"" + html_escape(alt) + "\" src=\"data:image/png;base64," + base64(png) + "\">";
}

std::string range_str(MotionType t, double lo, double hi) {
  if (t == MotionType::kRotation)
    return "[" + fmt("%.1f", lo * 180 / kPi) + "&deg;, " + fmt("%.1f", hi * 180 / kPi) + "&deg;]";
  if (t == MotionType::kTranslation) return "[" + fmt("%.3f", lo) + ", " + fmt("%.3f", hi) + "]";
  return "&ndash;";
}

std::string eval_table_html(const json& rep) {
  static constexpr const char* kF[] = {"type_acc", "type_acc_no_static", "axis_deg", "pivot_pct", "range_iou"};
  std::ostringstream s;
  s << "<table class=\"eval\"><tr><th>category</th><th>variant</th><th>shapes</th><th>TypeAcc</th>"
       "<th>TypeAcc w/o static</th><th>Axis&deg;</th><th>Centre %</th><th>RangeIoU</th><th>paper TypeAcc</th>"
       "<th>paper w/o static</th><th>paper Axis&deg;</th><th>paper Centre %</th><th>paper IoU</th></tr>\n";
  for (const auto& r : rep.at("rows")) {
    s << "<tr><td>" << html_escape(r["category"].get<std::string>()) << "</td><td>"
      << html_escape(r["variant"].get<std::string>()) << "</td><td>" << r.value("shapes", r.value("runs", 0))
      << "</td>";
    for (const char* f : kF) s << "<td>" << fmt("%.2f", r[f].get<double>()) << "</td>";
    for (const char* f : kF)
      s << "<td>" << (r.contains("paper") ? fmt("%.2f", r["paper"][f].get<double>()) : "-") << "</td>";
    s << "</tr>\n";
  }
  s << "</table>\n";
  return s.str();
}

struct ShapeViews {
  std::string id;
  const Shape* shape = nullptr;
  std::vector<PartView> views;
  bool has_gt = false;
};

// One shape's result against the reloaded shapes: its parts' predictions and ground truth.
ShapeViews shape_views(const ShapeResult& res, const std::map<std::string, const Shape*>& by_id,
                       const fs::path& input) {
  const std::string& id = res.shape_id;
  const auto it = by_id.find(id);
  if (it == by_id.end()) throw InputError("[export] shape " + id + " did not reload from " + input.string());
  const Shape& sh = *it->second;
  std::vector<PartView> views;
  for (const PartResult& p : res.parts) {
    PartView v;
    v.mobility_index = p.mobility_index;
    const int32_t fi = p.filtered_index;
    if (fi < 0 || size_t(fi) >= sh.parts.size() || sh.parts[size_t(fi)].mobility_index != v.mobility_index)
      throw InputError("[export] shape " + id + ": reloaded parts differ from the run's (part " + std::to_string(fi) +
                       ")");
    v.part = &sh.parts[size_t(fi)];
    if (v.part->mesh.F.rows() == 0) throw InputError("[export] shape " + id + ": reloaded without meshes");
    v.pred.type = p.type;
    v.pred.axis = p.axis;
    v.pred.center = p.origin;
    v.pred.min = p.lo, v.pred.max = p.hi;
    v.pred.no_limit = turns_freely(p.type, p.lo, p.hi);
    v.gt.type = p.gt.type;
    v.gt.axis = p.gt.axis;
    v.gt.center = p.gt.origin;
    v.gt.min = p.gt.rebased_lo, v.gt.max = p.gt.rebased_hi;
    v.gt.no_limit = turns_freely(p.gt.type, v.gt.min, v.gt.max);
    if (v.gt.movable() && v.gt.axis.norm() == 0) v.gt.type = MotionType::kStatic;
    v.confidence = p.confidence.joint;
    views.push_back(std::move(v));
  }
  return {id, &sh, std::move(views), true};
}

}  // namespace

std::string base64(std::string_view bytes) {
  static constexpr const char* kA = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string o;
  o.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = uint32_t(uint8_t(bytes[i])) << 16 | uint32_t(uint8_t(bytes[i + 1])) << 8 | uint8_t(bytes[i + 2]);
    o += kA[v >> 18 & 63];
    o += kA[v >> 12 & 63];
    o += kA[v >> 6 & 63];
    o += kA[v & 63];
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const uint32_t v = uint32_t(uint8_t(bytes[i])) << 16 | (two ? uint32_t(uint8_t(bytes[i + 1])) << 8 : 0u);
    o += kA[v >> 18 & 63];
    o += kA[v >> 12 & 63];
    o += two ? kA[v >> 6 & 63] : '=';
    o += '=';
  }
  return o;
}

namespace {

// A completed run's record and the configuration it ran with.
struct RunRecord {
  json run;
  fs::path input;
  RunConfig cfg;
};

RunRecord read_run_record(const fs::path& out) {
  if (!fs::exists(out / "run.json") || !fs::is_directory(out / "shapes"))
    throw InputError("[export] " + out.string() + " holds no completed ukmd-run output (run.json, shapes/)");
  RunRecord r;
  try {
    r.run = json::parse(read_text_file(out / "run.json"));
  } catch (const json::exception& e) {
    throw InputError("[export] malformed " + (out / "run.json").string() + ": " + e.what());
  }
  r.input = r.run.at("input").get<std::string>();
  if (!fs::exists(r.input)) throw InputError("[export] the run's input folder is gone: " + r.input.string());
  r.cfg = RunConfig::make(r.run.at("config").at("profile").get<std::string>());
  apply_run_config_json(r.run.at("config"), r.cfg);
  return r;
}

// Every shape file of the run, read and checked before anything is written, so that a bad
// one leaves no partial export behind; errors name the file.
std::vector<ShapeViews> read_shape_views(const fs::path& out, const Dataset& data, const fs::path& input) {
  std::map<std::string, const Shape*> by_id;
  for (const Shape& s : data.shapes) by_id[s.id] = &s;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(out / "shapes"))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<ShapeViews> all;
  for (const fs::path& f : files) {
    const ShapeResult res = parse_shape_result(read_text_file(f), f.string());
    try {
      all.push_back(shape_views(res, by_id, input));
    } catch (const InputError& e) {
      throw InputError(std::string(e.what()) + " (" + f.string() + ")");
    }
  }
  return all;
}

// URDF / MJCF and mobility_v2.json of one shape under `base`, of the prediction or the ground
// truth.
void export_model_files(const ShapeViews& one, const std::vector<MobilityEntry>& original, const fs::path& base,
                        bool use_gt, const ExportOptions& opt, ExportSummary& sum) {
  if (opt.urdf || opt.mjcf) {
    std::vector<KinPart> kp;
    for (const PartView& v : one.views) kp.push_back(kin_part(v, use_gt));
    ModelFormats formats;
    formats.urdf = opt.urdf;
    formats.mjcf = opt.mjcf;
    formats.sim = opt.sim;
    write_model(base / "urdf" / one.id, star_kinematics(one.id, kp), formats);
    sum.urdf_files += opt.urdf;
    sum.mjcf_files += opt.mjcf;
  }
  if (opt.mobility) {
    const fs::path mp = base / "mobility" / one.id / "mobility_v2.json";
    fs::create_directories(mp.parent_path());
    write_mobility(mp, mobility_entries(one.views, original, use_gt));
    ++sum.mobility_files;
  }
}

// One shape's section of report.html: its picture, its parts' table, its motion strips.
std::string shape_section_html(const ShapeViews& one, const std::string& overview_png,
                               std::span<const std::pair<size_t, std::string>> strips) {
  const std::string& id = one.id;
  std::ostringstream s;
  s << "<section><h2>" << html_escape(id) << "</h2>\n" << img_tag(overview_png, id) << "\n";
  s << "<table><tr><th>mobility</th><th>name</th><th>type</th><th>axis</th><th>origin</th>"
       "<th>range</th><th>conf. joint</th><th>GT type</th><th>GT axis</th><th>GT origin</th>"
       "<th>GT range (rebased)</th></tr>\n";
  for (const PartView& v : one.views) {
    const bool ok = v.pred.type == v.gt.type;
    s << "<tr" << (one.has_gt && !ok ? " class=\"wrong\"" : "") << "><td>" << v.mobility_index << "</td><td>"
      << html_escape(v.part->name) << "</td><td>" << motion_name(v.pred.type) << "</td><td>"
      << (v.pred.movable() ? vec_str(v.pred.axis) : "&ndash;") << "</td><td>"
      << (v.pred.type == MotionType::kRotation ? vec_str(v.pred.center) : "&ndash;") << "</td><td>"
      << range_str(v.pred.type, v.pred.min, v.pred.max) << "</td><td>";
    s << fmt("%.3f", v.confidence);
    if (one.has_gt)
      s << "</td><td>" << motion_name(v.gt.type) << "</td><td>" << (v.gt.movable() ? vec_str(v.gt.axis) : "&ndash;")
        << "</td><td>" << (v.gt.type == MotionType::kRotation ? vec_str(v.gt.center) : "&ndash;") << "</td><td>"
        << range_str(v.gt.type, v.gt.min, v.gt.max) << "</td></tr>\n";
    else s << "</td><td colspan=\"4\">-</td></tr>\n";
  }
  s << "</table>\n";
  for (const auto& [k, png] : strips) {
    const PartView& v = one.views[k];
    s << "<p class=\"strip\">mobility " << v.mobility_index << " (" << motion_name(v.pred.type) << ", "
      << range_str(v.pred.type, v.pred.min, v.pred.max) << ")<br>"
      << img_tag(png, id + " part " + std::to_string(v.mobility_index)) << "</p>\n";
  }
  s << "</section>\n";
  return s.str();
}

// The pictures of a run: per shape the prediction beside the ground truth and a strip per
// moving part, the contact sheet of all predictions, and the report's shape sections.
struct Pictures {
  Pictures(const ExportOptions& opt_) : opt(opt_) {
    ro.width = ro.height = opt.image_size;
    ro.samples_per_side = opt.samples_per_side;
    fo = ro;
    fo.width = fo.height = opt.frame_size;
  }
  const ExportOptions& opt;
  EmbreeDevice dev;
  RenderOptions ro, fo;  // shape pictures, strip frames
  std::vector<Image> sheet;
  std::vector<std::string> sheet_labels;
  std::ostringstream shapes_html;

  void add(const ShapeViews& one, const fs::path& ex, ExportSummary& sum) {
    const Image pred = shape_picture(dev, one.views, false, ro);
    Image overview = pred;
    if (one.has_gt) {
      const std::vector<Image> pair = {pred, shape_picture(dev, one.views, true, ro)};
      const std::vector<std::string> labels = {"predicted", "ground truth"};
      overview = contact_sheet(pair, 2, labels);
    }
    const std::string overview_png = png_bytes(overview);
    std::vector<std::pair<size_t, std::string>> strips;
    for (size_t k = 0; k < one.views.size(); ++k)
      if (one.views[k].pred.movable())
        strips.emplace_back(k, png_bytes(strip_picture(dev, one.views, k, opt.frames, fo)));
    if (opt.png) {
      put(ex / "png" / (one.id + ".png"), overview_png);
      ++sum.pngs;
      for (const auto& [k, png] : strips) {
        put(ex / "png" / (one.id + "_m" + std::to_string(one.views[k].mobility_index) + ".png"), png);
        ++sum.pngs;
      }
    }
    sheet.push_back(pred);
    sheet_labels.push_back(one.id);
    if (opt.report) shapes_html << shape_section_html(one, overview_png, strips);
  }
};

// report.html: the run's set-up, its evaluation, the contact sheet and every shape's section.
std::string report_html(const fs::path& out, const RunRecord& rec, const ExportSummary& sum,
                        const std::string& sheet_png, const std::string& shapes_html) {
  const std::vector<fs::path> outs = {out};
  const json rep = evaluate_runs(outs);
  const std::string cat = rec.run.value("category", std::string());
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>ukmd report: " << html_escape(cat)
    << "</title>\n<style>body{font-family:sans-serif;margin:1.5em;}table{border-collapse:collapse;margin:.5em 0;}"
       "td,th{border:1px solid #bbb;padding:2px 6px;font-size:90%;}th{background:#eee;}tr.wrong td{background:#fde;}"
       "img{max-width:100%;}section{border-top:2px solid #ccc;margin-top:1em;}.key span{padding:0 6px;color:#fff;}"
       "</style></head><body>\n";
  h << "<h1>ukmd run: " << html_escape(cat) << "</h1>\n<p>input " << html_escape(rec.input.string()) << ", seed "
    << rec.cfg.seed << ", profile " << html_escape(profile_name(rec.cfg.profile)) << ", " << sum.shapes
    << " shapes. Frame: the shape frame "
    << "after pose variation (+Y up); ranges relative to the pose shown (hinges in degrees).</p>\n";
  h << "<p class=\"key\">Colours: <span style=\"background:#ff8c1a\">moving</span> "
       "<span style=\"background:#4d80e6\">static</span> <span style=\"background:#e60d0d\">hinge axis</span> "
       "<span style=\"background:#0dbf1a\">slider axis</span>; rows in pink: predicted type differs from GT.</p>\n";
  h << "<h2>Evaluation (&sect;7)</h2>\n" << eval_table_html(rep);
  h << "<h2>Contact sheet</h2>\n" << img_tag(sheet_png, "contact sheet") << "\n";
  h << shapes_html << "</body></html>\n";
  return h.str();
}

}  // namespace

ExportSummary export_run(const fs::path& out, const ExportOptions& opt) {
  auto log = [&](const std::string& s) {
    if (opt.log) opt.log(s);
  };
  ExportSummary sum;
  const RunRecord rec = read_run_record(out);
  log("reloading " + rec.input.string() + " with the run's configuration");
  const Dataset data = load_run_dataset(rec.input, rec.cfg);
  const std::vector<ShapeViews> all = read_shape_views(out, data, rec.input);
  const fs::path ex = out / "export";
  std::optional<Pictures> pictures;
  if (opt.png || opt.report) pictures.emplace(opt);
  for (const ShapeViews& one : all) {
    if (one.views.empty()) continue;
    ++sum.shapes;
    sum.has_gt = sum.has_gt || one.has_gt;
    std::vector<MobilityEntry> original;
    if (opt.mobility) {
      const fs::path mf = one.shape->dir / "mobility_v2.json";
      original = parse_mobility(read_text_file(mf), mf.string(), true);
    }
    export_model_files(one, original, ex, false, opt, sum);
    if (opt.gt_files && one.has_gt) export_model_files(one, original, ex / "gt", true, opt, sum);
    if (pictures) pictures->add(one, ex, sum);
    log("exported " + one.id);
  }
  if (sum.shapes == 0) throw InputError("[export] " + out.string() + "/shapes holds no shape with parts");
  if (!pictures) return sum;
  const std::string sheet_png =
      png_bytes(contact_sheet(pictures->sheet, std::max(1, opt.sheet_columns), pictures->sheet_labels));
  if (opt.png) {
    put(ex / "png" / "contact_sheet.png", sheet_png);
    ++sum.pngs;
  }
  if (opt.report) {
    sum.report = out / "report.html";
    put(sum.report, report_html(out, rec, sum, sheet_png, pictures->shapes_html.str()));
  }
  return sum;
}

}  // namespace ukmd::pipeline
