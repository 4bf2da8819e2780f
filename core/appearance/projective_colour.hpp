#pragma once
// Video-infused colour (paper §4.2): per-vertex colour rho(i) projected from synchronised,
// calibrated camera frames and averaged over time, streaming.
//
// For vertex i, camera l at frame t (paper eq. for omega):
//   omega_li = chi_l(v_i) * 1 / D_l(v_i)^2 * (n_i · e_l),   normalised so sum_l omega_li = 1
//   c_i^t    = sum_l omega_li * I_l(Pi_l(v_i))               (bilinear, linear RGB)
//   rho(i)   = mean over the frames in which any camera saw i of c_i^t
// chi_l is 1 when the vertex faces the camera (n·e above a threshold), projects inside the image
// (all four bilinear taps), is not in the matte's background (where a mask is given), and is not
// behind the surface in the depth map rendered for that camera (render::ToonRenderer::
// render_depth); D_l is the vertex's distance to the camera centre over a reference distance.
// A camera with no synchronised frame (empty image) contributes nothing, and a frame in which no
// camera saw a vertex leaves that vertex's mean untouched.
#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <span>
#include <vector>

#include "core/appearance/camera.hpp"

namespace toonstage::appearance {

struct ProjectiveColourParams {
  // n·e below this is treated as not visible (grazing views smear colour). Range [0, 1).
  double min_facing = 0.1;
  // A vertex is occluded when it lies behind the depth map by more than
  //   depth_tolerance_abs + depth_tolerance_rel * z + slope term (one pixel's depth change at
  //   the vertex's viewing angle).
  double depth_tolerance_abs = 0.005;  // metres
  double depth_tolerance_rel = 0.005;
  // D = distance / reference_distance (the weights are normalised, so this only matters for
  // numerical range). > 0.
  double reference_distance = 3.0;
  // Frames are 8-bit sRGB-encoded (cameras, render_colour); decode to linear RGB like
  // TriMesh::C. Off: use the byte values / 255 as they are.
  bool srgb_frames = true;
};

// One camera at one synchronised instant.
struct CameraObservation {
  const Camera* camera = nullptr;
  cv::Mat image;  // CV_8UC3 BGR or CV_8UC1 at the camera's size; empty = no synchronised frame
  cv::Mat depth;  // CV_32FC1 camera-space z (+inf = empty), any size (scaled to the camera)
  cv::Mat mask;   // optional CV_8UC1 matte at the image's size: 0 = background
};

struct ProjectionStats {
  int cameras_used = 0;       // observations with a frame
  int vertices_coloured = 0;  // vertices seen by at least one camera this frame
  int vertex_views = 0;       // (vertex, camera) pairs with chi = 1
  int occluded_views = 0;     // rejected by the depth test
  int outside_views = 0;      // outside the image or on matted background
};

// The normalised weights omega (#V by k, rows summing to 1 or all zero) and the blended colour
// of one frame (#V by 3 linear RGB; rows with zero weight are 0). V and N are #V by 3 (N unit,
// outward).
ProjectionStats project_colours(const Eigen::MatrixXd& V, const Eigen::MatrixXd& N,
                                std::span<const CameraObservation> views,
                                const ProjectiveColourParams& params, Eigen::MatrixXf& weights,
                                Eigen::MatrixXf& colours);

// Streaming running mean of the per-frame colours.
class ProjectiveColour {
 public:
  // Throws toonstage::Error for vertex_count < 0 or parameters out of range.
  explicit ProjectiveColour(int vertex_count, ProjectiveColourParams params = {});

  // Adds one synchronised frame: the surface at that instant and whichever cameras matched it.
  ProjectionStats add_frame(const Eigen::MatrixXd& V, const Eigen::MatrixXd& N,
                            std::span<const CameraObservation> views);

  // rho: #V by 3 linear RGB running means; vertices never seen get `unseen`.
  Eigen::MatrixXf colours(const Eigen::RowVector3f& unseen = {0.5f, 0.5f, 0.5f}) const;
  // Frames that contributed to each vertex (0 = never seen).
  const Eigen::VectorXi& frame_counts() const { return counts_; }
  int frames_added() const { return frames_; }
  int vertex_count() const { return static_cast<int>(counts_.size()); }
  const ProjectiveColourParams& params() const { return params_; }
  void set_params(const ProjectiveColourParams& params);
  void reset();

 private:
  ProjectiveColourParams params_;
  Eigen::MatrixXd sum_;  // #V by 3
  Eigen::VectorXi counts_;
  int frames_ = 0;
  Eigen::MatrixXf weights_, frame_colours_;  // scratch
};

}  // namespace toonstage::appearance
