#include "ukmd/engine/mesh.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "ukmd/engine/check.h"

namespace ukmd {
namespace {

[[noreturn]] void obj_error(std::string_view name, int64_t line, const std::string& what) {
  std::ostringstream os;
  os << name << ":" << line << ": " << what;
  throw InputError(os.str());
}

bool is_space(char ch) { return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\v' || ch == '\f'; }

// Cursor over one line (no '\n' inside).
struct LineCursor {
  const char* p;
  const char* end;
  void skip_space() {
    while (p < end && is_space(*p)) ++p;
  }
  bool at_end() {
    skip_space();
    return p == end;
  }
  std::string_view token() {
    skip_space();
    const char* b = p;
    while (p < end && !is_space(*p)) ++p;
    return {b, static_cast<size_t>(p - b)};
  }
};

// Parses a whole token as a float; false on junk (std::from_chars accepts "nan"/"inf", which
// the caller rejects as non-finite separately so the message says which).
bool parse_float(std::string_view tok, float& out) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;  // from_chars rejects a leading '+', OBJ writers emit it
  auto [ptr, ec] = std::from_chars(b, e, out);
  if (ec == std::errc::result_out_of_range) {
    out = std::numeric_limits<float>::infinity();  // reported as non-finite
    return ptr == e;
  }
  return ec == std::errc() && ptr == e;
}

bool parse_int(std::string_view tok, int64_t& out) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;
  auto [ptr, ec] = std::from_chars(b, e, out);
  return ec == std::errc() && ptr == e && b != e;
}

}  // namespace

Mesh parse_obj(std::string_view text, std::string_view name) {
  std::vector<float> verts;
  std::vector<int32_t> tris;
  std::vector<int64_t> corners;                // resolved zero-based indices of the current face
  int64_t max_index = -1, max_index_line = 0;  // positive indices may point forward: check at end

  const char* p = text.data();
  const char* text_end = p + text.size();
  int64_t line_no = 0;
  while (p < text_end) {
    ++line_no;
    const char* nl = static_cast<const char*>(memchr(p, '\n', static_cast<size_t>(text_end - p)));
    const char* line_end = nl ? nl : text_end;
    LineCursor cur{p, line_end};
    p = nl ? nl + 1 : text_end;

    // Cut a trailing comment.
    if (const void* hash = memchr(cur.p, '#', static_cast<size_t>(cur.end - cur.p)))
      cur.end = static_cast<const char*>(hash);
    if (cur.at_end()) continue;
    const std::string_view key = cur.token();

    if (key == "v") {
      float xyz[3];
      for (int d = 0; d < 3; ++d) {
        const std::string_view tok = cur.token();
        if (tok.empty()) obj_error(name, line_no, "vertex has fewer than 3 coordinates");
        if (!parse_float(tok, xyz[d])) obj_error(name, line_no, "malformed number '" + std::string(tok) + "'");
        if (!std::isfinite(xyz[d])) obj_error(name, line_no, "non-finite coordinate '" + std::string(tok) + "'");
      }
      // Optional w or r g b: must still be numbers.
      while (!cur.at_end()) {
        const std::string_view tok = cur.token();
        float extra;
        if (!parse_float(tok, extra)) obj_error(name, line_no, "malformed number '" + std::string(tok) + "'");
      }
      verts.insert(verts.end(), xyz, xyz + 3);
    } else if (key == "f") {
      corners.clear();
      const int64_t nv = static_cast<int64_t>(verts.size() / 3);
      while (!cur.at_end()) {
        const std::string_view tok = cur.token();
        // Only the position index matters; vt and vn indices are checked for syntax only.
        const size_t slash = tok.find('/');
        const std::string_view vtok = tok.substr(0, slash);
        int64_t idx;
        if (!parse_int(vtok, idx)) obj_error(name, line_no, "malformed face index '" + std::string(tok) + "'");
        if (slash != std::string_view::npos) {
          std::string_view rest = tok.substr(slash + 1);
          const size_t slash2 = rest.find('/');
          const std::string_view vt = rest.substr(0, slash2);
          int64_t dummy;
          if (!vt.empty() && !parse_int(vt, dummy))
            obj_error(name, line_no, "malformed face index '" + std::string(tok) + "'");
          if (slash2 != std::string_view::npos) {
            const std::string_view vn = rest.substr(slash2 + 1);
            if (!parse_int(vn, dummy)) obj_error(name, line_no, "malformed face index '" + std::string(tok) + "'");
          } else if (vt.empty()) {
            obj_error(name, line_no, "malformed face index '" + std::string(tok) + "'");
          }
        }
        if (idx == 0) obj_error(name, line_no, "face index 0 (OBJ indices start at 1)");
        int64_t zero_based;
        if (idx < 0) {
          zero_based = nv + idx;  // -1 is the last vertex defined so far
          if (zero_based < 0)
            obj_error(name, line_no,
                      "relative face index " + std::to_string(idx) + " out of range (" + std::to_string(nv) +
                          " vertices so far)");
        } else {
          zero_based = idx - 1;
          if (zero_based > max_index) {
            max_index = zero_based;
            max_index_line = line_no;
          }
        }
        if (zero_based > std::numeric_limits<int32_t>::max()) obj_error(name, line_no, "face index too large");
        corners.push_back(zero_based);
      }
      if (corners.size() < 3) obj_error(name, line_no, "face has fewer than 3 corners");
      for (size_t k = 1; k + 1 < corners.size(); ++k) {  // fan around the first corner
        tris.push_back(static_cast<int32_t>(corners[0]));
        tris.push_back(static_cast<int32_t>(corners[k]));
        tris.push_back(static_cast<int32_t>(corners[k + 1]));
      }
    }
    // Everything else (vt, vn, vp, l, p, g, o, s, usemtl, mtllib, unknown) is ignored.
  }

  const int64_t nv = static_cast<int64_t>(verts.size() / 3);
  if (max_index >= nv)
    obj_error(name, max_index_line,
              "face index " + std::to_string(max_index + 1) + " out of range (" + std::to_string(nv) + " vertices)");

  Mesh m;
  m.V = Eigen::Map<const Points>(verts.data(), nv, 3);
  m.F = Eigen::Map<const Faces>(tris.data(), static_cast<Eigen::Index>(tris.size() / 3), 3);
  return m;
}

Mesh read_obj(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) obj_error(path.string(), 0, "cannot open file");
  std::string text;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) obj_error(path.string(), 0, "cannot read file");
  text.resize(static_cast<size_t>(size));
  in.seekg(0, std::ios::beg);
  if (!in.read(text.data(), size)) obj_error(path.string(), 0, "cannot read file");
  return parse_obj(text, path.string());
}

std::string obj_text(const Mesh& mesh) {
  check_mesh(mesh, "[write_obj]");
  std::string out;
  out.reserve(static_cast<size_t>(mesh.V.rows() * 40 + mesh.F.rows() * 24));
  char buf[64];
  auto put_float = [&](float x) {
    // Shortest representation that reads back to the same float.
    auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), x);
    (void)ec;
    out.append(buf, ptr);
  };
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    out += "v";
    for (int d = 0; d < 3; ++d) {
      out += ' ';
      put_float(mesh.V(i, d));
    }
    out += '\n';
  }
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    out += "f";
    for (int d = 0; d < 3; ++d) {
      out += ' ';
      auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), int64_t(mesh.F(f, d)) + 1);
      (void)ec;
      out.append(buf, ptr);
    }
    out += '\n';
  }
  return out;
}

void write_obj(const std::filesystem::path& path, const Mesh& mesh) {
  const std::string out = obj_text(mesh);
  std::ofstream os(path, std::ios::binary | std::ios::trunc);
  if (!os) throw std::runtime_error("[write_obj] cannot open " + path.string() + " for writing");
  os.write(out.data(), static_cast<std::streamsize>(out.size()));
  os.close();
  if (!os) throw std::runtime_error("[write_obj] failed writing " + path.string());
}

Mesh merge_meshes(std::span<const Mesh* const> meshes) {
  Eigen::Index nv = 0, nf = 0;
  for (const Mesh* m : meshes) {
    UKMD_CHECK(m != nullptr, "[merge_meshes] null mesh");
    nv += m->V.rows();
    nf += m->F.rows();
  }
  Mesh out;
  out.V.resize(nv, 3);
  out.F.resize(nf, 3);
  Eigen::Index ov = 0, of = 0;
  for (const Mesh* m : meshes) {
    out.V.middleRows(ov, m->V.rows()) = m->V;
    out.F.middleRows(of, m->F.rows()) = m->F.array() + static_cast<int32_t>(ov);
    ov += m->V.rows();
    of += m->F.rows();
  }
  UKMD_CHECK(nv <= std::numeric_limits<int32_t>::max(), "[merge_meshes] too many vertices: " << nv);
  return out;
}

Mesh merge_meshes(std::span<const Mesh> meshes) {
  std::vector<const Mesh*> ptrs;
  ptrs.reserve(meshes.size());
  for (const Mesh& m : meshes) ptrs.push_back(&m);
  return merge_meshes(std::span<const Mesh* const>(ptrs));
}

void check_mesh(const Mesh& mesh, std::string_view who) {
  if (mesh.F.size() == 0) return;
  const int32_t lo = mesh.F.minCoeff(), hi = mesh.F.maxCoeff();
  UKMD_CHECK(lo >= 0 && hi < mesh.V.rows(),
             who << " face index out of range [" << lo << ", " << hi << "] for " << mesh.V.rows() << " vertices");
}

Eigen::VectorXd face_areas(const Mesh& mesh) {
  check_mesh(mesh, "[face_areas]");
  Eigen::VectorXd area(mesh.F.rows());
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Vec3d a = mesh.V.row(mesh.F(f, 0)).cast<double>().transpose();
    const Vec3d b = mesh.V.row(mesh.F(f, 1)).cast<double>().transpose();
    const Vec3d c = mesh.V.row(mesh.F(f, 2)).cast<double>().transpose();
    area[f] = 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double surface_area(const Mesh& mesh) {
  const Eigen::VectorXd a = face_areas(mesh);
  double s = 0;
  for (Eigen::Index f = 0; f < a.size(); ++f) s += a[f];  // fixed order
  return s;
}

Aabb bounding_box(const Points& X) {
  Aabb box{Vec3f::Constant(std::numeric_limits<float>::infinity()),
           Vec3f::Constant(-std::numeric_limits<float>::infinity())};
  if (X.rows() == 0) return box;
  box.lo = X.colwise().minCoeff().transpose();
  box.hi = X.colwise().maxCoeff().transpose();
  return box;
}

}  // namespace ukmd
