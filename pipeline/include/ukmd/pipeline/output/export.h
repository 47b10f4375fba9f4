// Export of a finished ukmd-run output folder: kinematics files, pictures and an offline report.
// The run's shapes/<id>.json hold per-part predictions (keyed by mobility index, shape frame after
// pose variation) but no geometry; the geometry comes from reloading the input with the run's
// configuration (run.json "input" and "config", through load_run_dataset, i.e. the code path
// run_category used), which gives the same posed shapes. Everything exported is in that posed
// shape frame, ranges relative to the pose as loaded (0 = the pose the meshes are in).
//   export/urdf/<id>/          <id>.urdf, <id>.xml (MJCF) and the link OBJs both reference
//                              (star_kinematics: static parts merged into "base", each moving
//                              part a revolute / prismatic child of it; sim.h write_model:
//                              repaired visual meshes, convex collision pieces, inertia)
//   export/mobility/<id>/      mobility_v2.json (write_mobility; entry ids, parents and part node
//                              ids of the original file, the joint and limits predicted)
//   export/gt/{urdf,mobility}/ the same for the ground truth (only with gt_files)
//   export/png/<id>.png        the shape coloured by prediction (moving orange, static blue, hinge
//                              axes red, slider axes green), the ground truth beside it when the
//                              shape JSON carries one
//   export/png/<id>_m<k>.png   per predicted moving part (mobility index k): frames across its
//                              predicted range (render_strip)
//   export/png/contact_sheet.png   all shapes' prediction pictures, labelled by id
//   report.html                self-contained (images as base64 data URIs, no network): the
//                              evaluation table (evaluate_runs), per-shape pictures, parameters
// Every file is written atomically (temporary beside it, then rename); pictures are
// deterministic (same bytes for any thread count).
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "ukmd/pipeline/output/sim.h"

namespace ukmd::pipeline {

struct ExportOptions {
  bool urdf = true, mjcf = true, mobility = true, png = true, report = true;
  SimOptions sim;            // collision pieces and masses of the URDF / MJCF
  bool gt_files = false;     // also URDF / mobility for the ground truth (export/gt/)
  int image_size = 320;      // per-shape picture, square
  int frame_size = 192;      // each frame of a strip, square
  int frames = 5;            // frames per strip
  int samples_per_side = 2;  // anti-aliasing (RenderOptions)
  int sheet_columns = 6;
  std::function<void(const std::string&)> log;  // one line, no newline
};

struct ExportSummary {
  int shapes = 0;
  int urdf_files = 0, mjcf_files = 0, mobility_files = 0, pngs = 0;  // model files (not OBJs), JSONs, PNGs
  bool has_gt = false;
  std::filesystem::path report;  // empty when not written
};

// Exports `out` (a completed ukmd-run folder) as selected. Throws InputError when `out` holds no
// completed run, the input folder is gone, or the reloaded dataset does not match the shapes;
// std::runtime_error for I/O failures.
ExportSummary export_run(const std::filesystem::path& out, const ExportOptions& opt = {});

// Standard base64 (RFC 4648, padded) of `bytes`.
std::string base64(std::string_view bytes);

}  // namespace ukmd::pipeline
