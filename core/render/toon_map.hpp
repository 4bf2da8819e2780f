#pragma once
// The 1D toon map of paper §4.2: n·ℓ selects a discrete shading level ("variable quantization").
#include <opencv2/core.hpp>

#include <array>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace toonstage::render {

struct ToonMap {
  std::string name;
  // Display (sRGB, 8-bit) RGB levels, darkest first: level k is used for
  // n·ℓ in [k/N, (k+1)/N), with n·ℓ <= 0 (facing away from the light) giving level 0.
  std::vector<cv::Vec3b> levels;

  bool operator==(const ToonMap&) const = default;
};

inline constexpr int kMaxToonLevels = 256;

// The paper's blue-to-black stepwise map (5 levels: black, navy, blue, light blue, pale blue).
ToonMap default_toon_map();

// From RGB triples (each 0..255). Throws toonstage::Error on an empty list, more than
// kMaxToonLevels levels or a component out of range.
ToonMap make_toon_map(std::span<const std::array<int, 3>> rgb, std::string name = "custom");

// Reads a toon map file (OpenCV FileStorage YAML, as config/toonmaps/*.yaml):
//   name: blue-to-black
//   levels: [ [0, 0, 0], [12, 24, 80], ... ]     # RGB 0..255, darkest first
// Throws ParseError with the file (and the line of `levels` when it is the culprit).
ToonMap load_toon_map(const std::filesystem::path& file);

// Index of the level n·ℓ selects (the same rule the shader applies).
int toon_level_index(const ToonMap& map, double n_dot_l);

}  // namespace toonstage::render
