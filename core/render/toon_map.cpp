#include "core/render/toon_map.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

#include "core/common/error.hpp"

namespace toonstage::render {

ToonMap default_toon_map() {
  // Blue-to-black steps as in the paper's figures 10-12: deep shadow is black, lit regions step
  // through saturated blues to a pale highlight.
  static const std::array<int, 3> kLevels[] = {
      {0, 0, 0}, {16, 28, 92}, {36, 72, 170}, {80, 136, 230}, {170, 205, 255}};
  return make_toon_map(kLevels, "blue-to-black");
}

ToonMap make_toon_map(std::span<const std::array<int, 3>> rgb, std::string name) {
  if (rgb.empty()) throw Error("toon map '" + name + "': needs at least one level");
  if (rgb.size() > static_cast<std::size_t>(kMaxToonLevels))
    throw Error("toon map '" + name + "': at most " + std::to_string(kMaxToonLevels) +
                " levels, got " + std::to_string(rgb.size()));
  ToonMap m;
  m.name = std::move(name);
  for (std::size_t i = 0; i < rgb.size(); ++i) {
    for (int c : rgb[i])
      if (c < 0 || c > 255)
        throw Error("toon map '" + m.name + "': level " + std::to_string(i) +
                    " has a component outside 0..255");
    m.levels.emplace_back(static_cast<uchar>(rgb[i][0]), static_cast<uchar>(rgb[i][1]),
                          static_cast<uchar>(rgb[i][2]));
  }
  return m;
}

namespace {
std::size_t line_of(const std::filesystem::path& file, const std::string& key) {
  std::ifstream in(file);
  std::string line;
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    const auto p = line.find_first_not_of(" \t");
    if (p != std::string::npos && line.compare(p, key.size() + 1, key + ":") == 0) return n;
  }
  return 0;
}
}  // namespace

ToonMap load_toon_map(const std::filesystem::path& file) {
  if (!std::filesystem::exists(file)) throw ParseError(file.string(), "no such file");
  cv::FileStorage fs;
  try {
    if (!fs.open(file.string(), cv::FileStorage::READ))
      throw ParseError(file.string(), "not a readable YAML toon map");
  } catch (const cv::Exception& e) {
    throw ParseError(file.string(), "not a readable YAML toon map: " + e.msg);
  }
  auto bad = [&](const std::string& msg) -> ParseError {
    const std::size_t line = line_of(file, "levels");
    if (line) return ParseError(file.string(), ParseError::AtLine{line}, msg);
    return ParseError(file.string(), msg);
  };
  cv::FileNode levels = fs["levels"];
  if (levels.empty() || !levels.isSeq())
    throw bad("key 'levels' must be a list of [R, G, B] triples");
  if (levels.size() > static_cast<std::size_t>(kMaxToonLevels))
    throw bad("key 'levels': at most " + std::to_string(kMaxToonLevels) + " levels");
  std::vector<std::array<int, 3>> rgb;
  int i = 0;
  for (auto it = levels.begin(); it != levels.end(); ++it, ++i) {
    cv::FileNode n = *it;
    if (!n.isSeq() || n.size() != 3) throw bad("level " + std::to_string(i) + " must be [R, G, B]");
    std::array<int, 3> c{};
    for (int k = 0; k < 3; ++k) {
      cv::FileNode v = n[k];
      if (!v.isInt() && !v.isReal())
        throw bad("level " + std::to_string(i) + " has a non-numeric component");
      const double x = v.real();
      if (!(x >= 0 && x <= 255) || x != std::floor(x))
        throw bad("level " + std::to_string(i) + " component must be an integer 0..255");
      c[k] = static_cast<int>(x);
    }
    rgb.push_back(c);
  }
  std::string name = file.stem().string();
  if (auto n = fs["name"]; n.isString()) name = n.string();
  try {
    return make_toon_map(rgb, name);
  } catch (const Error& e) {
    throw bad(e.what());
  }
}

int toon_level_index(const ToonMap& map, double n_dot_l) {
  const int n = static_cast<int>(map.levels.size());
  const double d = std::clamp(n_dot_l, 0.0, 1.0);
  return std::min(static_cast<int>(d * n), n - 1);
}

}  // namespace toonstage::render
