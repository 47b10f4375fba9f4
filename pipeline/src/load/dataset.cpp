#include "ukmd/pipeline/load/dataset.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <sstream>

#include "load_internal.h"
#include "ukmd/engine/box.h"
#include "ukmd/engine/components.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/sampling.h"
#include "ukmd/pipeline/load/mobility.h"
#include "ukmd/pipeline/load/pose.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;

uint64_t shape_stream(const std::string& id) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : id) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

namespace {

// Independent streams per processing step, so that switching one option off (e.g. the up
// rotation) leaves the random choices of every other step unchanged.
enum Stream : uint64_t { kRoots0 = 1, kPreGraph, kPose, kUp, kRoots1, kFilter, kGraph, kJoints };

// A shape's parts as read, before filtering: meshes, ground truth and names by mobility index.
struct LoadedParts {
  std::vector<Mesh> meshes;
  std::vector<GroundTruth> gt;
  std::vector<std::string> names;
  std::vector<const Mesh*> ptrs() const {
    std::vector<const Mesh*> v;
    for (const Mesh& m : meshes) v.push_back(&m);
    return v;
  }
};

// §1.3: every part's mesh, ground truth and name; a movable part whose range excludes its
// rest pose skips the shape.
LoadedParts take_parts(const fs::path& dir, RawShape& raw) {
  const size_t n = raw.parts.size();
  LoadedParts lp{std::vector<Mesh>(n), std::vector<GroundTruth>(n), std::vector<std::string>(n)};
  for (size_t k = 0; k < n; ++k) {
    const GroundTruth& g = raw.parts[k].entry.gt;
    if (g.movable() && !range_contains_rest(g.min, g.max)) {
      std::ostringstream os;
      os << (dir / "mobility_v2.json").string() << ": entry " << k << " ('" << raw.parts[k].entry.name << "', "
         << raw.parts[k].entry.joint << ") range [" << g.min << ", " << g.max << "] excludes the rest pose";
      throw ShapeSkipped(DropReason::kRangeExcludesRest, os.str());
    }
    lp.meshes[k] = std::move(raw.parts[k].mesh);
    lp.gt[k] = g;
    lp.names[k] = raw.parts[k].entry.name;
  }
  return lp;
}

// §1.6: the parts that pass the filters (finite samples, one point component, not too small
// against the whole shape), in mobility order; each other part is dropped with its reason.
std::vector<int32_t> filter_parts(const std::string& id, const LoadedParts& lp, const LoadConfig& cfg, const Rng& frng,
                                  std::vector<Drop>& drops) {
  const int32_t n = int32_t(lp.meshes.size());
  const auto ptrs = lp.ptrs();
  Rng r0 = frng.split(0);
  const Mesh whole = merge_meshes(std::span<const Mesh* const>(ptrs));
  const float S = min_volume_box(sample_surface(whole, cfg.filter_samples, r0)).z.maxCoeff();
  std::vector<int> verdict(static_cast<size_t>(n), -1);  // -1 kept, else DropReason
  std::vector<std::string> why(static_cast<size_t>(n));
  parallel_for(0, n, [&](int64_t k) {
    Rng r = frng.split(static_cast<uint64_t>(k) + 1);
    const Points pc = sample_surface(lp.meshes[k], cfg.filter_samples, r);
    if (!pc.allFinite()) {
      verdict[k] = static_cast<int>(DropReason::kPartNonFinite);
      return;
    }
    const int32_t comps = count_point_components(pc);
    if (comps >= 2) {
      verdict[k] = static_cast<int>(DropReason::kPartMultiComponent);
      why[k] = std::to_string(comps) + " point components";
      return;
    }
    const double ratio = min_volume_box(pc).z.maxCoeff() / S;
    if (ratio < cfg.small_part_ratio) {
      verdict[k] = static_cast<int>(DropReason::kPartTooSmall);
      why[k] = "size ratio " + std::to_string(ratio) + " < " + std::to_string(cfg.small_part_ratio);
    }
  });
  std::vector<int32_t> kept;
  for (int32_t k = 0; k < n; ++k) {
    if (verdict[k] < 0) {
      kept.push_back(k);
    } else {
      drops.push_back(
          {id, k, static_cast<DropReason>(verdict[k]),
           "entry " + std::to_string(k) + " ('" + lp.names[k] + "')" + (why[k].empty() ? "" : ": " + why[k])});
    }
  }
  if (kept.size() <= 1)
    throw ShapeSkipped(DropReason::kTooFewParts,
                       std::to_string(kept.size()) + " of " + std::to_string(n) + " parts left after filtering");
  return kept;
}

// The kept parts renumbered 0..m-1, with their meshes, measures, root labels, ground truth
// and the parts each one carries (§1.5) in the new numbering.
void make_parts(RawShape& raw, LoadedParts& lp, std::span<const int32_t> kept, const GroundContact& ground,
                const std::vector<std::vector<int32_t>>& carried, Shape& shape) {
  const int32_t n = int32_t(lp.meshes.size()), m = int32_t(kept.size());
  std::vector<int32_t> new_id(static_cast<size_t>(n), -1);
  for (int32_t i = 0; i < m; ++i) new_id[kept[i]] = i;
  shape.parts.resize(static_cast<size_t>(m));
  for (int32_t i = 0; i < m; ++i) {
    const int32_t k = kept[i];
    Part& p = shape.parts[i];
    RawPart& rp = raw.parts[k];
    p.id = i;
    p.mobility_index = k;
    p.mobility_id = rp.entry.id;
    p.name = rp.entry.name;
    p.joint = rp.entry.joint;
    p.objs = std::move(rp.objs);
    p.mesh = std::move(lp.meshes[k]);
    p.area = surface_area(p.mesh);
    p.aabb = bounding_box(p.mesh);
    p.is_root = ground.root[k];
    p.footprint = ground.footprint[k];
    p.gt = lp.gt[k];
    for (int32_t q : carried[k])
      if (new_id[q] >= 0) p.carried.push_back(new_id[q]);
  }
}

// §1.7 graph and §2 joints of the kept parts; a graph without edges or with a part that
// touches nothing skips the shape.
void graph_and_joints(const LoadConfig& cfg, const Rng& rng, Shape& shape, std::vector<Joint>& joints) {
  std::vector<const Mesh*> kept_ptrs;
  for (const Part& p : shape.parts) kept_ptrs.push_back(&p.mesh);
  shape.graph = geometric_part_graph(kept_ptrs, cfg.graph_samples, cfg.graph_threshold, cfg.graph_fresh_samples,
                                     cfg.graph_fallback_all_parts, rng.split(kGraph));
  if (shape.graph.num_edges() == 0) throw ShapeSkipped(DropReason::kGraphNoEdges, "part graph has no edge");
  if (shape.graph.has_isolated()) {
    int32_t lone = 0;
    while (!shape.graph.adj[lone].empty()) ++lone;
    throw ShapeSkipped(DropReason::kGraphIsolatedPart,
                       "part " + std::to_string(lone) + " ('" + shape.parts[lone].name + "') has no neighbour");
  }
  shape.cut_parts = articulation_points(shape.graph);
  joints = build_joints(shape.parts, shape.graph, cfg, rng.split(kJoints));
}

void process_shape(const fs::path& dir, const LoadConfig& cfg, Shape& shape, std::vector<Joint>& joints,
                   std::vector<Drop>& drops) {
  const std::string id = dir.filename().string();
  const Rng rng = Rng(cfg.seed).split(shape_stream(id));
  RawShape raw = read_raw_shape(dir, cfg.unknown_joint_as_static);
  if (!cfg.category.empty() && raw.category != cfg.category)
    throw ShapeSkipped(DropReason::kCategoryMismatch, (dir / "meta.json").string() + ": model_cat '" + raw.category +
                                                          "', expected '" + cfg.category + "'");
  LoadedParts lp = take_parts(dir, raw);
  // §1.4, §1.5 (and G3): on all parts.
  const std::vector<bool> roots0 = label_roots(lp.ptrs(), cfg.root_samples, cfg.root_band, rng.split(kRoots0)).root;
  const PartGraph pre = pre_part_graph(lp.ptrs(), lp.names, cfg, rng.split(kPreGraph));
  const auto carried =
      vary_pose(lp.meshes, lp.gt, roots0, pre, cfg.pose_level, cfg.fix_slider_child_centre, rng.split(kPose));
  if (cfg.random_up_rotation) {
    Rng up = rng.split(kUp);
    shape.up_rotation = apply_up_rotation(lp.meshes, lp.gt, up);
  }
  const GroundContact ground1 = label_roots(lp.ptrs(), cfg.root_samples, cfg.root_band, rng.split(kRoots1));
  const std::vector<int32_t> kept = filter_parts(id, lp, cfg, rng.split(kFilter), drops);
  make_parts(raw, lp, kept, ground1, carried, shape);
  if (cfg.relabel_roots_after_filter) {
    std::vector<const Mesh*> ptrs;
    for (const Part& p : shape.parts) ptrs.push_back(&p.mesh);
    const GroundContact g = label_roots(ptrs, cfg.root_samples, cfg.root_band, rng.split(kRoots1).split(1));
    for (size_t i = 0; i < shape.parts.size(); ++i)
      shape.parts[i].is_root = g.root[i], shape.parts[i].footprint = g.footprint[i];
  }
  graph_and_joints(cfg, rng, shape, joints);
  for (Joint& j : joints) j.shape_id = id;
  shape.id = id;
  shape.dir = dir;
  shape.category = raw.category;
  shape.num_mobility_parts = int32_t(raw.parts.size());
  shape.num_joints = static_cast<int32_t>(joints.size());
  if (!cfg.keep_meshes)
    for (Part& p : shape.parts) p.mesh = Mesh{};
}

}  // namespace

bool load_shape(const fs::path& dir, const LoadConfig& cfg, Shape& shape, std::vector<Joint>& joints,
                std::vector<Drop>& drops) {
  const std::string id = dir.filename().string();
  shape = Shape{};
  joints.clear();
  auto fail = [&](DropReason r, const std::string& what) {
    shape = Shape{};
    joints.clear();
    drops.push_back({id, -1, r, what});
    return false;
  };
  try {
    process_shape(dir, cfg, shape, joints, drops);
    return true;
  } catch (const ShapeSkipped& e) {
    return fail(e.reason, e.what());
  } catch (const InputError& e) {
    return fail(DropReason::kMalformedFile, e.what());
  } catch (const std::exception& e) {
    return fail(DropReason::kInternalError, e.what());
  }
}

Dataset load_dataset(const fs::path& root, const LoadConfig& cfg) {
  cfg.validate();
  const auto t0 = std::chrono::steady_clock::now();
  std::error_code ec;
  if (!fs::is_directory(root, ec)) throw InputError("[pipeline] " + root.string() + ": not a readable folder");
  std::vector<fs::path> dirs;
  if (fs::is_regular_file(root / "mobility_v2.json", ec)) {
    dirs.push_back(root);
  } else {
    for (const auto& e : fs::directory_iterator(root, ec)) {
      const std::string name = e.path().filename().string();
      if (e.is_directory(ec) && !name.empty() && name[0] != '.') dirs.push_back(e.path());
    }
    if (ec) throw InputError("[pipeline] " + root.string() + ": cannot list (" + ec.message() + ")");
  }
  std::sort(dirs.begin(), dirs.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename().string() < b.filename().string(); });

  struct Slot {
    bool ok = false;
    Shape shape;
    std::vector<Joint> joints;
    std::vector<Drop> drops;
  };
  std::vector<Slot> slots(dirs.size());
  parallel_for(0, static_cast<int64_t>(dirs.size()), [&](int64_t i) {
    Slot& s = slots[i];
    s.ok = load_shape(dirs[i], cfg, s.shape, s.joints, s.drops);
  });

  Dataset ds;
  ds.root = root;
  ds.category = cfg.category;
  ds.stats.folders = static_cast<int32_t>(dirs.size());
  for (Slot& s : slots) {
    for (Drop& d : s.drops) ds.drops.push_back(std::move(d));
    if (!s.ok) continue;
    if (ds.category.empty()) ds.category = s.shape.category;
    const int32_t si = static_cast<int32_t>(ds.shapes.size());
    s.shape.first_joint = static_cast<int32_t>(ds.joints.size());
    for (Joint& j : s.joints) {
      j.shape_index = si;
      j.index = static_cast<int32_t>(ds.joints.size());
      ds.joints.push_back(std::move(j));
    }
    ds.shapes.push_back(std::move(s.shape));
  }
  if (ds.shapes.empty()) {
    std::map<std::string, int> by_reason;
    for (const Drop& d : ds.drops)
      if (d.part < 0) ++by_reason[std::string(to_string(d.reason))];
    std::ostringstream os;
    os << "[pipeline] " << root.string() << ": no loadable shape among " << dirs.size() << " folder(s)";
    for (const auto& [r, c] : by_reason) os << "; " << r << ": " << c;
    if (!ds.drops.empty()) os << " (first: " << ds.drops.front().shape_id << ": " << ds.drops.front().detail << ")";
    throw InputError(os.str());
  }
  ds.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return ds;
}

}  // namespace ukmd::pipeline

namespace ukmd::pipeline {

namespace {
bool is_object_folder(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p / "mobility_v2.json", ec);
}
}  // namespace

std::vector<fs::path> category_folders(const fs::path& root) {
  std::vector<fs::path> cats;
  std::error_code ec;
  if (is_object_folder(root)) return cats;
  for (const auto& e : fs::directory_iterator(root, ec)) {
    if (!e.is_directory(ec)) continue;
    if (is_object_folder(e.path())) return {};  // root is a category folder
    for (const auto& f : fs::directory_iterator(e.path(), ec))
      if (f.is_directory(ec) && is_object_folder(f.path())) {
        cats.push_back(e.path());
        break;
      }
  }
  std::sort(cats.begin(), cats.end());
  return cats;
}

}  // namespace ukmd::pipeline
