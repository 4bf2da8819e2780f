#include "core/surface/mesh_io.hpp"

#include "core/common/error.hpp"
#include "core/surface/heat_weights.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string_view>
#include <unordered_map>

namespace toonstage::surface {

float srgb_to_linear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}
float linear_to_srgb(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

namespace {

std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open " + path.string());
  std::ostringstream s;
  s << in.rdbuf();
  return std::move(s).str();
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_double(std::string_view s, double& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(v);
}
bool parse_long(std::string_view s, long long& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string ext_of(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

}  // namespace

TriMesh read_obj(const std::filesystem::path& path, const MeshReadOptions& options) {
  const std::string text = read_file(path);
  const std::string file = path.string();
  std::vector<std::array<double, 3>> pos, nrm;
  std::vector<std::array<double, 2>> tex;
  std::vector<std::array<float, 3>> col;
  bool any_colour = false;
  struct Corner {
    long long v, t, n;
  };
  std::vector<std::array<Corner, 3>> tris;
  bool in_group = options.group.empty();
  std::size_t line_no = 0, start = 0;
  std::vector<Corner> poly;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string_view line(text.data() + start, end - start);
    start = end + 1;
    ++line_no;
    auto tok = split(line);
    if (tok.empty() || tok[0][0] == '#') {
      if (end == text.size()) break;
      continue;
    }
    auto fail = [&](const std::string& msg) {
      throw ParseError(file, ParseError::AtLine{line_no}, msg);
    };
    const std::string_view kw = tok[0];
    if (kw == "v") {
      if (tok.size() != 4 && tok.size() != 7) fail("'v' needs 3 coordinates (or 3 + r g b)");
      std::array<double, 3> p{};
      for (int k = 0; k < 3; ++k) {
        if (!parse_double(tok[static_cast<std::size_t>(k + 1)], p[static_cast<std::size_t>(k)])) {
          fail("bad number '" + std::string(tok[static_cast<std::size_t>(k + 1)]) + "'");
        }
      }
      pos.push_back(p);
      std::array<float, 3> c{0.8f, 0.8f, 0.8f};
      if (tok.size() == 7) {
        any_colour = true;
        for (int k = 0; k < 3; ++k) {
          double x;
          if (!parse_double(tok[static_cast<std::size_t>(k + 4)], x)) fail("bad colour value");
          if (x > 1.0) x /= 255.0;  // some writers use 0..255
          c[static_cast<std::size_t>(k)] =
              srgb_to_linear(static_cast<float>(std::clamp(x, 0.0, 1.0)));
        }
      }
      col.push_back(c);
      if (static_cast<std::int64_t>(pos.size()) > options.max_elements) fail("too many vertices");
    } else if (kw == "vt") {
      if (tok.size() < 3) fail("'vt' needs 2 coordinates");
      std::array<double, 2> t{};
      if (!parse_double(tok[1], t[0]) || !parse_double(tok[2], t[1]))
        fail("bad texture coordinate");
      tex.push_back(t);
    } else if (kw == "vn") {
      if (tok.size() != 4) fail("'vn' needs 3 coordinates");
      std::array<double, 3> n{};
      for (int k = 0; k < 3; ++k) {
        if (!parse_double(tok[static_cast<std::size_t>(k + 1)], n[static_cast<std::size_t>(k)]))
          fail("bad normal");
      }
      nrm.push_back(n);
    } else if (kw == "g" || kw == "o") {
      if (!options.group.empty()) {
        in_group = false;
        for (std::size_t k = 1; k < tok.size(); ++k) in_group |= tok[k] == options.group;
      }
    } else if (kw == "f") {
      if (tok.size() < 4) fail("a face needs at least 3 vertices");
      poly.clear();
      for (std::size_t k = 1; k < tok.size(); ++k) {
        Corner c{-1, -1, -1};
        std::string_view s = tok[k];
        long long* fields[3] = {&c.v, &c.t, &c.n};
        int field = 0;
        while (true) {
          const std::size_t slash = s.find('/');
          const std::string_view part = s.substr(0, slash);
          if (field > 2) fail("bad face corner '" + std::string(tok[k]) + "'");
          if (!part.empty()) {
            long long idx;
            if (!parse_long(part, idx) || idx == 0)
              fail("bad index in '" + std::string(tok[k]) + "'");
            const long long count = field == 0   ? static_cast<long long>(pos.size())
                                    : field == 1 ? static_cast<long long>(tex.size())
                                                 : static_cast<long long>(nrm.size());
            const long long resolved = idx < 0 ? count + idx : idx - 1;  // OBJ is 1-based
            if (resolved < 0 || resolved >= count) {
              fail("index " + std::to_string(idx) + " out of range (" + std::to_string(count) +
                   " defined so far)");
            }
            *fields[field] = resolved;
          } else if (field == 0) {
            fail("face corner without a vertex index");
          }
          if (slash == std::string_view::npos) break;
          s = s.substr(slash + 1);
          ++field;
        }
        poly.push_back(c);
      }
      if (in_group) {
        for (std::size_t k = 1; k + 1 < poly.size(); ++k)
          tris.push_back({poly[0], poly[k], poly[k + 1]});
        if (static_cast<std::int64_t>(tris.size()) > options.max_elements) fail("too many faces");
      }
    }
    if (end == text.size()) break;
  }
  if (tris.empty()) {
    throw ParseError(
        file, options.group.empty() ? "no faces" : "no faces in group '" + options.group + "'");
  }
  // Vertices: all in file order, or (with a group) the used ones in file order.
  std::vector<int> remap(pos.size(), -1);
  int n = 0;
  if (options.group.empty()) {
    for (std::size_t i = 0; i < pos.size(); ++i) remap[i] = n++;
  } else {
    for (const auto& t : tris) {
      for (const auto& c : t) remap[static_cast<std::size_t>(c.v)] = 0;
    }
    for (auto& r : remap) {
      if (r == 0) r = n++;
    }
  }
  TriMesh m;
  m.V.resize(n, 3);
  for (std::size_t i = 0; i < pos.size(); ++i) {
    if (remap[i] >= 0) m.V.row(remap[i]) << pos[i][0], pos[i][1], pos[i][2];
  }
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  bool has_uv = !tex.empty(), has_n = !nrm.empty();
  if (has_uv) m.UV.setZero(n, 2);
  if (has_n) m.N.setZero(n, 3);
  std::vector<char> uv_set(has_uv ? static_cast<std::size_t>(n) : 0, 0);
  std::vector<char> n_set(has_n ? static_cast<std::size_t>(n) : 0, 0);
  for (std::size_t f = 0; f < tris.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const Corner& c = tris[f][static_cast<std::size_t>(k)];
      const int v = remap[static_cast<std::size_t>(c.v)];
      m.F(static_cast<Eigen::Index>(f), k) = v;
      // Per-vertex attributes: the first corner that names one wins (seams keep one side).
      if (has_uv && c.t >= 0 && !uv_set[static_cast<std::size_t>(v)]) {
        m.UV.row(v) << tex[static_cast<std::size_t>(c.t)][0], tex[static_cast<std::size_t>(c.t)][1];
        uv_set[static_cast<std::size_t>(v)] = 1;
      }
      if (has_n && c.n >= 0 && !n_set[static_cast<std::size_t>(v)]) {
        const auto& nn = nrm[static_cast<std::size_t>(c.n)];
        m.N.row(v) = Eigen::RowVector3d(nn[0], nn[1], nn[2]).normalized();
        n_set[static_cast<std::size_t>(v)] = 1;
      }
    }
  }
  if (has_n && std::find(n_set.begin(), n_set.end(), 0) != n_set.end()) {
    m.N = vertex_normals(m.V, m.F);  // incomplete normals: recompute them all
  }
  if (any_colour) {
    m.C.resize(n, 3);
    for (std::size_t i = 0; i < pos.size(); ++i) {
      if (remap[i] >= 0) m.C.row(remap[i]) << col[i][0], col[i][1], col[i][2];
    }
  }
  return m;
}

namespace {

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

bool ply_type(std::string_view s, PlyType& t) {
  static const std::pair<const char*, PlyType> names[] = {
      {"char", PlyType::kI8},    {"int8", PlyType::kI8},     {"uchar", PlyType::kU8},
      {"uint8", PlyType::kU8},   {"short", PlyType::kI16},   {"int16", PlyType::kI16},
      {"ushort", PlyType::kU16}, {"uint16", PlyType::kU16},  {"int", PlyType::kI32},
      {"int32", PlyType::kI32},  {"uint", PlyType::kU32},    {"uint32", PlyType::kU32},
      {"float", PlyType::kF32},  {"float32", PlyType::kF32}, {"double", PlyType::kF64},
      {"float64", PlyType::kF64}};
  for (const auto& [n, v] : names) {
    if (s == n) {
      t = v;
      return true;
    }
  }
  return false;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::kI8:
    case PlyType::kU8: return 1;
    case PlyType::kI16:
    case PlyType::kU16: return 2;
    case PlyType::kI32:
    case PlyType::kU32:
    case PlyType::kF32: return 4;
    case PlyType::kF64: return 8;
  }
  return 1;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kF32;
  bool list = false;
  PlyType count_type = PlyType::kU8;
};
struct PlyElement {
  std::string name;
  std::int64_t count = 0;
  std::vector<PlyProperty> props;
};

// Sequential reader over the body of a PLY file, ASCII or binary.
class PlyBody {
 public:
  PlyBody(const std::string& data, std::size_t pos, int format, std::size_t line, std::string file)
      : d_(data), pos_(pos), format_(format), line_(line), file_(std::move(file)) {}

  double value(PlyType t) {
    if (format_ == 0) return ascii();
    const std::size_t n = ply_size(t);
    if (pos_ + n > d_.size()) fail("unexpected end of file");
    unsigned char b[8];
    std::memcpy(b, d_.data() + pos_, n);
    const bool big = format_ == 2;
    if (big != (std::endian::native == std::endian::big)) std::reverse(b, b + n);
    pos_ += n;
    switch (t) {
      case PlyType::kI8: return static_cast<double>(static_cast<std::int8_t>(b[0]));
      case PlyType::kU8: return b[0];
      case PlyType::kI16: {
        std::int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::kU16: {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::kI32: {
        std::int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::kU32: {
        std::uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::kF32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::kF64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }
  [[noreturn]] void fail(const std::string& msg) const {
    if (format_ == 0) throw ParseError(file_, ParseError::AtLine{line_}, msg);
    throw ParseError(file_, ParseError::AtByte{pos_}, msg);
  }
  std::size_t remaining() const { return d_.size() - pos_; }
  bool ascii_format() const { return format_ == 0; }

 private:
  double ascii() {
    while (pos_ < d_.size() && std::isspace(static_cast<unsigned char>(d_[pos_]))) {
      if (d_[pos_] == '\n') ++line_;
      ++pos_;
    }
    std::size_t e = pos_;
    while (e < d_.size() && !std::isspace(static_cast<unsigned char>(d_[e]))) ++e;
    if (e == pos_) fail("unexpected end of file");
    double v;
    if (!parse_double(std::string_view(d_.data() + pos_, e - pos_), v)) {
      fail("bad number '" + d_.substr(pos_, std::min<std::size_t>(e - pos_, 32)) + "'");
    }
    pos_ = e;
    return v;
  }
  const std::string& d_;
  std::size_t pos_;
  int format_;  // 0 ascii, 1 little endian, 2 big endian
  std::size_t line_;
  std::string file_;
};

}  // namespace

TriMesh read_ply(const std::filesystem::path& path, const MeshReadOptions& options) {
  const std::string data = read_file(path);
  const std::string file = path.string();
  std::size_t pos = 0, line = 0;
  int format = -1;
  std::vector<PlyElement> elements;
  auto header_fail = [&](const std::string& msg) {
    throw ParseError(file, ParseError::AtLine{line}, msg);
  };
  while (true) {
    const std::size_t e = data.find('\n', pos);
    if (e == std::string::npos) {
      ++line;
      header_fail("header without end_header");
    }
    const std::string_view l(data.data() + pos, e - pos);
    pos = e + 1;
    ++line;
    const auto tok = split(l);
    if (line == 1) {
      if (tok.size() != 1 || tok[0] != "ply") header_fail("not a PLY file (no 'ply' magic)");
      continue;
    }
    if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "format") {
      if (tok.size() < 2) header_fail("bad format line");
      if (tok[1] == "ascii")
        format = 0;
      else if (tok[1] == "binary_little_endian")
        format = 1;
      else if (tok[1] == "binary_big_endian")
        format = 2;
      else
        header_fail("unknown format '" + std::string(tok[1]) + "'");
    } else if (tok[0] == "element") {
      long long count = 0;  // header_fail throws; clang cannot see it
      if (tok.size() != 3 || !parse_long(tok[2], count) || count < 0)
        header_fail("bad element line");
      if (count > options.max_elements)
        header_fail("element count " + std::to_string(count) + " too large");
      elements.push_back({std::string(tok[1]), count, {}});
    } else if (tok[0] == "property") {
      if (elements.empty()) header_fail("property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.list = true;
        if (!ply_type(tok[2], p.count_type) || !ply_type(tok[3], p.type))
          header_fail("bad list property types");
        p.name = tok[4];
      } else if (tok.size() == 3) {
        if (!ply_type(tok[1], p.type))
          header_fail("unknown property type '" + std::string(tok[1]) + "'");
        p.name = tok[2];
      } else {
        header_fail("bad property line");
      }
      elements.back().props.push_back(p);
    } else if (tok[0] == "end_header") {
      break;
    } else {
      header_fail("unknown header line '" + std::string(tok[0]) + "'");
    }
  }
  if (format < 0) header_fail("no format line");
  PlyBody body(data, pos, format, line, file);
  TriMesh m;
  std::vector<std::array<int, 3>> faces;
  bool got_vertices = false;
  for (const auto& el : elements) {
    // The smallest a row can be: count must fit in what is left of the file.
    std::size_t min_row = 0;
    for (const auto& p : el.props) min_row += p.list ? ply_size(p.count_type) : ply_size(p.type);
    if (format == 0) min_row = 2 * el.props.size();
    if (min_row > 0 && static_cast<std::uint64_t>(el.count) > body.remaining() / min_row) {
      body.fail("element '" + el.name + "' claims " + std::to_string(el.count) +
                " rows, more than the file holds");
    }
    const bool is_vertex = el.name == "vertex", is_face = el.name == "face";
    int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, ir = -1, ig = -1, ib = -1, iu = -1,
        iv = -1, ifl = -1;
    for (int k = 0; k < static_cast<int>(el.props.size()); ++k) {
      const std::string& n = el.props[static_cast<std::size_t>(k)].name;
      if (n == "x")
        ix = k;
      else if (n == "y")
        iy = k;
      else if (n == "z")
        iz = k;
      else if (n == "nx")
        inx = k;
      else if (n == "ny")
        iny = k;
      else if (n == "nz")
        inz = k;
      else if (n == "red" || n == "r")
        ir = k;
      else if (n == "green" || n == "g")
        ig = k;
      else if (n == "blue" || n == "b")
        ib = k;
      else if (n == "s" || n == "u" || n == "texture_u")
        iu = k;
      else if (n == "t" || n == "v" || n == "texture_v")
        iv = k;
      else if (n == "vertex_indices" || n == "vertex_index")
        ifl = k;
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) body.fail("vertex element without x, y, z");
      got_vertices = true;
      const auto n = static_cast<Eigen::Index>(el.count);
      m.V.resize(n, 3);
      if (inx >= 0 && iny >= 0 && inz >= 0) m.N.resize(n, 3);
      if (ir >= 0 && ig >= 0 && ib >= 0) m.C.resize(n, 3);
      if (iu >= 0 && iv >= 0) m.UV.resize(n, 2);
      std::vector<double> row(el.props.size());
      for (Eigen::Index i = 0; i < n; ++i) {
        for (std::size_t k = 0; k < el.props.size(); ++k) {
          const auto& p = el.props[k];
          if (p.list) {
            const auto c = static_cast<std::int64_t>(body.value(p.count_type));
            if (c < 0 || c > 1 << 20) body.fail("bad list length");
            for (std::int64_t q = 0; q < c; ++q) body.value(p.type);
            row[k] = 0;
          } else {
            row[k] = body.value(p.type);
          }
        }
        m.V.row(i) << row[static_cast<std::size_t>(ix)], row[static_cast<std::size_t>(iy)],
            row[static_cast<std::size_t>(iz)];
        if (m.N.size())
          m.N.row(i) << row[static_cast<std::size_t>(inx)], row[static_cast<std::size_t>(iny)],
              row[static_cast<std::size_t>(inz)];
        if (m.UV.size())
          m.UV.row(i) << row[static_cast<std::size_t>(iu)], row[static_cast<std::size_t>(iv)];
        if (m.C.size()) {
          const bool bytes = el.props[static_cast<std::size_t>(ir)].type == PlyType::kU8;
          for (int a = 0; a < 3; ++a) {
            const int idx = a == 0 ? ir : a == 1 ? ig : ib;
            double c = row[static_cast<std::size_t>(idx)];
            if (bytes) c /= 255.0;
            m.C(i, a) = srgb_to_linear(static_cast<float>(std::clamp(c, 0.0, 1.0)));
          }
        }
      }
      if (!m.V.allFinite()) body.fail("non-finite vertex coordinate");
    } else {
      for (std::int64_t i = 0; i < el.count; ++i) {
        for (std::size_t k = 0; k < el.props.size(); ++k) {
          const auto& p = el.props[k];
          if (!p.list) {
            body.value(p.type);
            continue;
          }
          const double cnt = body.value(p.count_type);
          if (cnt < 0 || cnt > (1 << 20)) body.fail("bad list length");
          const auto c = static_cast<int>(cnt);
          if (is_face && static_cast<int>(k) == ifl) {
            if (c < 3) body.fail("a face needs at least 3 vertices");
            std::array<int, 3> tri{};
            int first = 0, prev = 0;
            for (int q = 0; q < c; ++q) {
              const double v = body.value(p.type);
              if (!got_vertices || v < 0 || v >= static_cast<double>(m.V.rows()) ||
                  v != std::floor(v)) {
                body.fail("face index " + std::to_string(static_cast<long long>(v)) +
                          " out of range");
              }
              const int vi = static_cast<int>(v);
              if (q == 0)
                first = vi;
              else if (q >= 2) {
                tri = {first, prev, vi};
                faces.push_back(tri);
              }
              prev = vi;
            }
            if (static_cast<std::int64_t>(faces.size()) > options.max_elements)
              body.fail("too many faces");
          } else {
            for (int q = 0; q < c; ++q) body.value(p.type);
          }
        }
      }
    }
  }
  if (!got_vertices) throw ParseError(file, "no vertex element");
  m.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) {
    m.F.row(static_cast<Eigen::Index>(f)) << faces[f][0], faces[f][1], faces[f][2];
  }
  if (m.N.size()) m.N.rowwise().normalize();
  return m;
}

namespace {

TriMesh read_assimp_mesh(const std::filesystem::path& path, Character* character);

}  // namespace

TriMesh read_mesh(const std::filesystem::path& path, const MeshReadOptions& options) {
  const std::string e = ext_of(path);
  if (e == ".obj") return read_obj(path, options);
  if (e == ".ply") return read_ply(path, options);
  if (!options.group.empty()) throw Error("mesh groups can only be selected in OBJ files");
  return read_assimp_mesh(path, nullptr);
}

void write_obj(const std::filesystem::path& path, const TriMesh& m) {
  std::ofstream out(path);
  if (!out) throw Error("cannot write " + path.string());
  out << "# toonstage mesh: " << m.vertex_count() << " vertices, " << m.face_count() << " faces\n";
  char buf[160];
  const bool c = m.C.rows() == m.V.rows(), uv = m.UV.rows() == m.V.rows(),
             n = m.N.rows() == m.V.rows();
  for (int i = 0; i < m.vertex_count(); ++i) {
    if (c) {
      std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g %.6g %.6g %.6g\n", m.V(i, 0), m.V(i, 1),
                    m.V(i, 2), linear_to_srgb(m.C(i, 0)), linear_to_srgb(m.C(i, 1)),
                    linear_to_srgb(m.C(i, 2)));
    } else {
      std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g\n", m.V(i, 0), m.V(i, 1), m.V(i, 2));
    }
    out << buf;
  }
  for (int i = 0; uv && i < m.vertex_count(); ++i) {
    std::snprintf(buf, sizeof buf, "vt %.9g %.9g\n", m.UV(i, 0), m.UV(i, 1));
    out << buf;
  }
  for (int i = 0; n && i < m.vertex_count(); ++i) {
    std::snprintf(buf, sizeof buf, "vn %.6g %.6g %.6g\n", m.N(i, 0), m.N(i, 1), m.N(i, 2));
    out << buf;
  }
  for (int f = 0; f < m.face_count(); ++f) {
    out << 'f';
    for (int k = 0; k < 3; ++k) {
      const int v = m.F(f, k) + 1;
      out << ' ' << v;
      if (uv && n)
        out << '/' << v << '/' << v;
      else if (uv)
        out << '/' << v;
      else if (n)
        out << "//" << v;
    }
    out << '\n';
  }
  if (!out) throw Error("error writing " + path.string());
}

void write_ply(const std::filesystem::path& path, const TriMesh& m) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error("cannot write " + path.string());
  const bool c = m.C.rows() == m.V.rows(), uv = m.UV.rows() == m.V.rows(),
             n = m.N.rows() == m.V.rows();
  out << "ply\nformat binary_little_endian 1.0\ncomment toonstage\nelement vertex "
      << m.vertex_count() << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (n) out << "property float nx\nproperty float ny\nproperty float nz\n";
  if (uv) out << "property float s\nproperty float t\n";
  if (c) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out << "element face " << m.face_count()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  static_assert(std::endian::native == std::endian::little,
                "PLY writer assumes a little-endian host");
  std::vector<char> row;
  for (int i = 0; i < m.vertex_count(); ++i) {
    row.clear();
    auto put_f = [&](double v) {
      const float f = static_cast<float>(v);
      const char* p = reinterpret_cast<const char*>(&f);
      row.insert(row.end(), p, p + 4);
    };
    for (int a = 0; a < 3; ++a) put_f(m.V(i, a));
    if (n)
      for (int a = 0; a < 3; ++a) put_f(m.N(i, a));
    if (uv)
      for (int a = 0; a < 2; ++a) put_f(m.UV(i, a));
    if (c) {
      for (int a = 0; a < 3; ++a) {
        row.push_back(static_cast<char>(std::lround(255.0f * linear_to_srgb(m.C(i, a)))));
      }
    }
    out.write(row.data(), static_cast<std::streamsize>(row.size()));
  }
  for (int f = 0; f < m.face_count(); ++f) {
    const char three = 3;
    out.write(&three, 1);
    for (int k = 0; k < 3; ++k) {
      const std::int32_t v = m.F(f, k);
      out.write(reinterpret_cast<const char*>(&v), 4);
    }
  }
  if (!out) throw Error("error writing " + path.string());
}

void write_mesh(const std::filesystem::path& path, const TriMesh& mesh) {
  const std::string e = ext_of(path);
  if (e == ".obj") return write_obj(path, mesh);
  if (e == ".ply") return write_ply(path, mesh);
  throw Error("cannot write '" + e + "' meshes (use .obj or .ply): " + path.string());
}

std::filesystem::path sequence_frame_path(const std::filesystem::path& dir, int index,
                                          const std::string& extension, const std::string& prefix) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "_%06d", index);
  return dir / (prefix + buf + extension);
}

MeshSequenceWriter::MeshSequenceWriter(std::filesystem::path dir, std::string extension,
                                       std::string prefix)
    : dir_(std::move(dir)), extension_(std::move(extension)), prefix_(std::move(prefix)) {
  if (extension_ != ".obj" && extension_ != ".ply") {
    throw Error("mesh sequences are .obj or .ply, not '" + extension_ + "'");
  }
  std::filesystem::create_directories(dir_);
}

void MeshSequenceWriter::write(const TriMesh& mesh) {
  write_mesh(sequence_frame_path(dir_, next_, extension_, prefix_), mesh);
  ++next_;
}

namespace {
// Natural order: digit runs compare by value.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      std::string_view x(a.data() + i, i2 - i), y(b.data() + j, j2 - j);
      while (x.size() > 1 && x[0] == '0') x.remove_prefix(1);
      while (y.size() > 1 && y[0] == '0') y.remove_prefix(1);
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}
}  // namespace

MeshSequenceReader::MeshSequenceReader(const std::filesystem::path& dir, MeshReadOptions options)
    : options_(std::move(options)) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    throw Error("mesh sequence: no folder " + dir.string());
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string e = ext_of(entry.path());
    if (entry.is_regular_file() && (e == ".obj" || e == ".ply")) files_.push_back(entry.path());
  }
  if (files_.empty()) throw Error("mesh sequence: no .obj or .ply file in " + dir.string());
  std::sort(files_.begin(), files_.end(), [](const auto& a, const auto& b) {
    return natural_less(a.filename().string(), b.filename().string());
  });
}

TriMesh MeshSequenceReader::read(int i) {
  if (i < 0 || i >= frame_count()) throw Error("mesh sequence: no frame " + std::to_string(i));
  TriMesh m = read_mesh(frame_path(i), options_);
  const std::string name = frame_path(i).string();
  if (vertices_ < 0) {
    // The first frame read defines the connectivity.
    vertices_ = m.V.rows();
    faces_ = m.F;
    return m;
  }
  if (m.V.rows() != vertices_) {
    throw ParseError(name, "frame has " + std::to_string(m.V.rows()) + " vertices, the sequence " +
                               std::to_string(vertices_));
  }
  if (m.F.rows() != faces_.rows() || m.F != faces_) {
    throw ParseError(name, "frame's faces differ from the sequence's first frame (" +
                               std::to_string(m.F.rows()) + " vs " + std::to_string(faces_.rows()) +
                               " faces)");
  }
  return m;
}

namespace {

Eigen::Matrix4d to_eigen(const aiMatrix4x4& a) {
  Eigen::Matrix4d m;
  m << a.a1, a.a2, a.a3, a.a4, a.b1, a.b2, a.b3, a.b4, a.c1, a.c2, a.c3, a.c4, a.d1, a.d2, a.d3,
      a.d4;
  return m;
}

Eigen::Matrix4d global_of(const aiNode* n) {
  Eigen::Matrix4d g = Eigen::Matrix4d::Identity();
  for (; n; n = n->mParent) g = to_eigen(n->mTransformation) * g;
  return g;
}

void collect_meshes(const aiNode* n, std::vector<std::pair<const aiNode*, unsigned>>& out) {
  for (unsigned i = 0; i < n->mNumMeshes; ++i) out.emplace_back(n, n->mMeshes[i]);
  for (unsigned c = 0; c < n->mNumChildren; ++c) collect_meshes(n->mChildren[c], out);
}

TriMesh read_assimp_mesh(const std::filesystem::path& path, Character* character) {
  Assimp::Importer importer;
  const aiScene* scene =
      importer.ReadFile(path.string(), aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                           aiProcess_LimitBoneWeights | aiProcess_SortByPType);
  if (!scene || !scene->mRootNode) {
    throw ParseError(path.string(), std::string("Assimp: ") + importer.GetErrorString());
  }
  std::vector<std::pair<const aiNode*, unsigned>> meshes;
  collect_meshes(scene->mRootNode, meshes);
  // Bones: name -> bind-pose global matrix (inverse of the offset matrix, in mesh space).
  std::map<std::string, Eigen::Matrix4d> bind;
  for (const auto& [node, mi] : meshes) {
    const aiMesh* mesh = scene->mMeshes[mi];
    for (unsigned b = 0; b < mesh->mNumBones; ++b) {
      const aiBone* bone = mesh->mBones[b];
      // A bone that no node carries cannot be posed: the skin would silently lose its weights.
      if (!scene->mRootNode->FindNode(bone->mName)) {
        throw ParseError(path.string(), std::string("the skin references bone '") +
                                            bone->mName.C_Str() +
                                            "', which is not in the file's node hierarchy");
      }
      for (unsigned w = 0; w < bone->mNumWeights; ++w) {
        if (bone->mWeights[w].mVertexId >= mesh->mNumVertices ||
            !std::isfinite(bone->mWeights[w].mWeight) || bone->mWeights[w].mWeight < 0) {
          throw ParseError(path.string(), std::string("bone '") + bone->mName.C_Str() +
                                              "' has a bad weight (vertex " +
                                              std::to_string(bone->mWeights[w].mVertexId) + " of " +
                                              std::to_string(mesh->mNumVertices) + ")");
        }
      }
      bind.emplace(bone->mName.C_Str(), to_eigen(bone->mOffsetMatrix).inverse());
    }
  }
  std::vector<std::string> joint_names;
  std::unordered_map<std::string, int> joint_index;
  motion::Skeleton skeleton;
  if (character && !bind.empty()) {
    // Joints: bone nodes in depth-first order (parents first); parent = nearest bone ancestor.
    std::vector<const aiNode*> order;
    std::vector<const aiNode*> stack = {scene->mRootNode};
    while (!stack.empty()) {
      const aiNode* n = stack.back();
      stack.pop_back();
      if (bind.count(n->mName.C_Str())) order.push_back(n);
      for (unsigned c = n->mNumChildren; c-- > 0;) stack.push_back(n->mChildren[c]);
    }
    std::vector<int> roots;
    for (const aiNode* n : order) {
      const aiNode* p = n->mParent;
      while (p && !bind.count(p->mName.C_Str())) p = p->mParent;
      if (!p) roots.push_back(0);
    }
    const bool synthetic_root = roots.size() != 1;
    using motion::Channel;
    const std::vector<Channel> root_ch = {Channel::kXposition, Channel::kYposition,
                                          Channel::kZposition, Channel::kZrotation,
                                          Channel::kYrotation, Channel::kXrotation};
    const std::vector<Channel> rot = {Channel::kZrotation, Channel::kYrotation,
                                      Channel::kXrotation};
    std::vector<Eigen::Vector3d> rest;
    if (synthetic_root) {
      skeleton.add_joint("Root", -1, Eigen::Vector3d::Zero(), root_ch);
      rest.push_back(Eigen::Vector3d::Zero());
    }
    for (const aiNode* n : order) {
      const std::string name = n->mName.C_Str();
      const Eigen::Vector3d p = bind.at(name).block<3, 1>(0, 3);
      const aiNode* a = n->mParent;
      while (a && !bind.count(a->mName.C_Str())) a = a->mParent;
      const int parent = a ? joint_index.at(a->mName.C_Str()) : (synthetic_root ? 0 : -1);
      const Eigen::Vector3d offset =
          parent < 0 ? p : Eigen::Vector3d(p - rest[static_cast<std::size_t>(parent)]);
      const int j = skeleton.add_joint(name, parent, offset, parent < 0 ? root_ch : rot);
      joint_index[name] = j;
      rest.push_back(p);
    }
  }
  // Merge every triangle mesh. Skinned meshes stay in mesh (bind) space; others get their node's
  // global transform.
  TriMesh out;
  std::vector<Eigen::Vector3d> V, N;
  std::vector<Eigen::Vector2d> UV;
  std::vector<Eigen::Vector3f> C;
  std::vector<Eigen::Vector3i> F;
  std::vector<Eigen::Triplet<double>> weights;
  bool all_uv = true, all_c = true, all_n = true;
  for (const auto& [node, mi] : meshes) {
    const aiMesh* mesh = scene->mMeshes[mi];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const Eigen::Matrix4d M = mesh->mNumBones > 0 ? Eigen::Matrix4d::Identity() : global_of(node);
    const int base = static_cast<int>(V.size());
    all_uv &= mesh->HasTextureCoords(0);
    all_c &= mesh->HasVertexColors(0);
    all_n &= mesh->HasNormals();
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const auto& p = mesh->mVertices[v];
      V.push_back((M * Eigen::Vector4d(p.x, p.y, p.z, 1)).head<3>());
      if (mesh->HasNormals()) {
        const auto& n = mesh->mNormals[v];
        N.push_back((M.block<3, 3>(0, 0) * Eigen::Vector3d(n.x, n.y, n.z)).normalized());
      }
      if (mesh->HasTextureCoords(0))
        UV.emplace_back(mesh->mTextureCoords[0][v].x, mesh->mTextureCoords[0][v].y);
      if (mesh->HasVertexColors(0)) {
        const auto& c = mesh->mColors[0][v];
        // Assimp hands over file colours as stored (sRGB for glTF vertex colours is linear by
        // spec; keep them as linear).
        C.emplace_back(c.r, c.g, c.b);
      }
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      F.emplace_back(base + int(face.mIndices[0]), base + int(face.mIndices[1]),
                     base + int(face.mIndices[2]));
    }
    if (character) {
      for (unsigned b = 0; b < mesh->mNumBones; ++b) {
        const aiBone* bone = mesh->mBones[b];
        const auto it = joint_index.find(bone->mName.C_Str());
        if (it == joint_index.end()) continue;
        for (unsigned w = 0; w < bone->mNumWeights; ++w) {
          if (bone->mWeights[w].mWeight > 0) {
            weights.emplace_back(base + int(bone->mWeights[w].mVertexId), it->second,
                                 bone->mWeights[w].mWeight);
          }
        }
      }
    }
  }
  if (F.empty()) throw ParseError(path.string(), "no triangles");
  out.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  for (std::size_t i = 0; i < V.size(); ++i)
    out.V.row(static_cast<Eigen::Index>(i)) = V[i].transpose();
  out.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  for (std::size_t i = 0; i < F.size(); ++i)
    out.F.row(static_cast<Eigen::Index>(i)) = F[i].transpose();
  if (all_n && N.size() == V.size()) {
    out.N.resize(out.V.rows(), 3);
    for (std::size_t i = 0; i < N.size(); ++i)
      out.N.row(static_cast<Eigen::Index>(i)) = N[i].transpose();
  } else {
    out.N = vertex_normals(out.V, out.F);
  }
  if (all_uv && UV.size() == V.size()) {
    out.UV.resize(out.V.rows(), 2);
    for (std::size_t i = 0; i < UV.size(); ++i)
      out.UV.row(static_cast<Eigen::Index>(i)) = UV[i].transpose();
  }
  if (all_c && C.size() == V.size()) {
    out.C.resize(out.V.rows(), 3);
    for (std::size_t i = 0; i < C.size(); ++i)
      out.C.row(static_cast<Eigen::Index>(i)) = C[i].transpose();
  }
  if (character) {
    character->skeleton = skeleton;
    if (!weights.empty()) {
      SkinWeights W(out.V.rows(), skeleton.size());
      W.setFromTriplets(weights.begin(), weights.end());
      // Rows normalised; a vertex no bone names goes to the nearest joint rigidly.
      const Eigen::MatrixX3d P = motion::rest_positions(skeleton);
      std::vector<Eigen::Triplet<double>> t;
      for (int i = 0; i < W.outerSize(); ++i) {
        double sum = 0;
        for (SkinWeights::InnerIterator it(W, i); it; ++it) sum += it.value();
        if (sum > 0) {
          for (SkinWeights::InnerIterator it(W, i); it; ++it)
            t.emplace_back(i, int(it.col()), it.value() / sum);
        } else {
          Eigen::Index j;
          (P.rowwise() - out.V.row(i)).rowwise().squaredNorm().minCoeff(&j);
          t.emplace_back(i, static_cast<int>(j), 1.0);
        }
      }
      character->weights.resize(W.rows(), W.cols());
      character->weights.setFromTriplets(t.begin(), t.end());
    }
  }
  return out;
}

}  // namespace

Character read_character(const std::filesystem::path& path) {
  Character c;
  c.mesh = read_assimp_mesh(path, &c);
  // A skeleton without a skin: weights by heat diffusion.
  if (!c.has_skin() && c.skeleton.size() > 1) c.weights = heat_weights(c.mesh, c.skeleton);
  return c;
}

}  // namespace toonstage::surface
