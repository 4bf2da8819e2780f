#include "core/appearance/colour_io.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "core/common/error.hpp"
#include "core/surface/mesh_io.hpp"

namespace toonstage::appearance {

namespace {
bool is_mesh_file(const std::filesystem::path& f) {
  std::string e = f.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e == ".ply" || e == ".obj" || e == ".gltf" || e == ".glb" || e == ".fbx" || e == ".dae";
}
}  // namespace

Eigen::MatrixXf read_vertex_colours(const std::filesystem::path& file, int expected_vertices) {
  if (!std::filesystem::exists(file)) throw ParseError(file.string(), "no such file");
  if (is_mesh_file(file)) {
    const surface::TriMesh m = surface::read_mesh(file);
    if (m.C.rows() == 0) throw ParseError(file.string(), "the mesh has no vertex colours");
    if (expected_vertices >= 0 && m.C.rows() != expected_vertices)
      throw ParseError(file.string(), "has colours for " + std::to_string(m.C.rows()) +
                                          " vertices, the mesh has " +
                                          std::to_string(expected_vertices));
    return m.C;
  }
  std::ifstream in(file);
  if (!in) throw ParseError(file.string(), "cannot open");
  std::vector<float> values;
  std::string line;
  std::size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    float rgb[3];
    const char* p = line.c_str();
    const char* end = p + line.size();
    for (int k = 0; k < 3; ++k) {
      while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
      auto [next, ec] = std::from_chars(p, end, rgb[k]);
      if (ec != std::errc())
        throw ParseError(file.string(), ParseError::AtLine{n}, "expected three numbers r g b");
      if (!(rgb[k] >= 0.0f && rgb[k] <= 1.0f))
        throw ParseError(file.string(), ParseError::AtLine{n},
                         "colour component outside [0, 1] (linear RGB)");
      p = next;
    }
    while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
    if (p != end)
      throw ParseError(file.string(), ParseError::AtLine{n}, "more than three values on the line");
    if (expected_vertices >= 0 && values.size() / 3 >= static_cast<std::size_t>(expected_vertices))
      throw ParseError(
          file.string(), ParseError::AtLine{n},
          "more colours than the mesh's " + std::to_string(expected_vertices) + " vertices");
    values.insert(values.end(), rgb, rgb + 3);
  }
  const auto rows = static_cast<Eigen::Index>(values.size() / 3);
  if (expected_vertices >= 0 && rows != expected_vertices)
    throw ParseError(file.string(), ParseError::AtLine{n},
                     "has " + std::to_string(rows) + " colours, the mesh has " +
                         std::to_string(expected_vertices) + " vertices");
  Eigen::MatrixXf C(rows, 3);
  for (Eigen::Index i = 0; i < rows; ++i)
    for (int k = 0; k < 3; ++k) C(i, k) = values[static_cast<std::size_t>(i * 3 + k)];
  return C;
}

void write_vertex_colours(const std::filesystem::path& file, const Eigen::MatrixXf& colours) {
  if (colours.size() > 0 && colours.cols() != 3) throw Error("colours must be #V by 3");
  std::FILE* f = std::fopen(file.string().c_str(), "w");
  if (!f) throw Error("cannot write " + file.string());
  std::fprintf(f, "# toonstage per-vertex colours: linear RGB, one vertex per line\n");
  for (Eigen::Index i = 0; i < colours.rows(); ++i)
    std::fprintf(f, "%.6f %.6f %.6f\n", static_cast<double>(colours(i, 0)),
                 static_cast<double>(colours(i, 1)), static_cast<double>(colours(i, 2)));
  const bool ok = std::fclose(f) == 0;
  if (!ok) throw Error("cannot write " + file.string());
}

}  // namespace toonstage::appearance
