#pragma once
// Per-vertex colour files (the rho of projective colour, or any colour set for a template).
//
// Text format, one vertex per line in vertex order: "r g b" (spaces or commas), linear RGB in
// [0, 1]; blank lines and lines starting with '#' are ignored. A mesh file (.ply, .obj, ...)
// with vertex colours is also accepted by read_vertex_colours (its C, decoded from sRGB).
#include <Eigen/Core>

#include <filesystem>

namespace toonstage::appearance {

// Reads #V by 3 linear RGB. `expected_vertices` >= 0 checks the count (ParseError otherwise).
// Throws ParseError with the file and line on malformed text.
Eigen::MatrixXf read_vertex_colours(const std::filesystem::path& file, int expected_vertices = -1);

// Writes the text format (6 decimals).
void write_vertex_colours(const std::filesystem::path& file, const Eigen::MatrixXf& colours);

}  // namespace toonstage::appearance
