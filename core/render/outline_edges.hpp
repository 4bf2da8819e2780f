#pragma once
// The mesh edges along which the toon renderer's screen-space outline test can fire, so that the
// test runs only in thin bands around them instead of at every pixel of the figure (on llvmpipe
// the per-pixel test over the figure's screen box was 45 % of a 720p toon frame).
//
// The outline test marks a pixel when a tap beside it differs in coverage, jumps in depth or
// turns the facet normal past the crease angle. In the drawn image those discontinuities lie on
// projected mesh edges of three kinds, and only there:
//   contour   the two faces of the edge face opposite ways on screen (or one is degenerate):
//             the figure's outline against the background and every occluding edge, which is
//             also where depth jumps;
//   boundary  an edge with one face (open meshes), or with more than two (non-manifold);
//   crease    the two faces' normals differ by more than the crease angle (less a margin, for
//             the renderer's float arithmetic).
// Not found: lines where two parts of the surface intersect without sharing an edge, and normal
// turns spread over several faces thinner than the outline's taps. The renderer's every-pixel
// search (OutlineSearch::kEveryPixel) finds those too.
#include <Eigen/Core>

#include <array>
#include <vector>

namespace toonstage::render {

// A rectangle of whole pixels: columns x0..x1-1, rows y0..y1-1.
struct PixelRect {
  int x0, y0, x1, y1;
};

// Rectangles of `tile` x `tile` pixel cells (runs of cells along a row merged) that hold every
// pixel whose centre lies within `half_width` of one of the `edges` (vertex pairs; their
// positions on screen in uv, #V by 2, OpenCV pixel convention), clipped to width x height.
// Cells aligned to the rasteriser's blocks, and few of them, cost less on llvmpipe than a thin
// quad per edge (each triangle costs set-up, and a thin one shades whole blocks for few pixels).
std::vector<PixelRect> band_rectangles(const std::vector<std::array<int, 2>>& edges,
                                       const Eigen::MatrixXd& uv, double half_width, int width,
                                       int height, int tile = 8);

class OutlineEdges {
 public:
  // Edge-face adjacency of F (#F by 3 vertex indices); O(#F log #F).
  explicit OutlineEdges(const Eigen::MatrixXi& F);

  // The candidate edges (vertex index pairs) for one view. V: #V by 3 world positions (for face
  // normals); uv: #V by 2 positions on screen, as drawn (for facing). `crease_angle_deg` is the
  // renderer's crease angle.
  const std::vector<std::array<int, 2>>& candidates(const Eigen::MatrixXd& V,
                                                    const Eigen::MatrixXd& uv,
                                                    double crease_angle_deg);

  std::size_t edge_count() const { return edges_.size(); }

  // How far below the crease angle an edge is still a candidate, in degrees.
  static constexpr double kCreaseMarginDeg = 5.0;

 private:
  struct Edge {
    int a, b;       // vertices
    int f0, f1;     // adjacent faces; f1 = -1 for a boundary edge
    bool manifold;  // false when more than two faces share it
  };
  Eigen::MatrixXi F_;
  std::vector<Edge> edges_;
  std::vector<signed char> facing_;  // per face: +1, -1, 0 (degenerate on screen)
  std::vector<Eigen::Vector3d> normals_;
  std::vector<std::array<int, 2>> candidates_;
};

}  // namespace toonstage::render
