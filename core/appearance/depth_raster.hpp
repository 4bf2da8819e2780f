#pragma once
// A CPU z-buffer of a triangle mesh seen by a camera: the visibility input of projective colour
// without a GL context. Same contract as render::ToonRenderer::render_depth (camera-space z per
// pixel, +inf where empty, lens distortion applied per vertex), so either can feed
// CameraObservation::depth. On llvmpipe, which is triangle-bound, this is the faster choice for
// dense meshes at visibility resolutions (see docs/performance.md); on a GPU prefer the renderer.
#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <vector>

#include "core/appearance/camera.hpp"
#include "core/surface/mesh.hpp"

namespace toonstage::appearance {

// width x height CV_32FC1 (the camera is scaled to that size). Triangles with a vertex nearer
// than `near_z` (or behind the camera) are skipped. With `closure` (surface::closure(V, F) of a
// closed mesh, computed once per topology by the caller) back faces are skipped too: hidden from
// a camera outside the mesh, they are half the work. Throws toonstage::Error on bad sizes or
// face indices out of range.
cv::Mat rasterise_depth(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Camera& camera,
                        int width, int height, double near_z = 0.01,
                        surface::Closure closure = surface::Closure::kOpen);

// One depth map per camera, each at the camera's size times `scale` (at least 1x1), the cameras
// rasterised in parallel on OpenCV's thread pool (cv::parallel_for_): the four maps of a stage
// frame are independent, and a 2-core box would otherwise leave one core idle. Same errors as
// rasterise_depth (the first one is rethrown after all cameras are done).
std::vector<cv::Mat> rasterise_depths(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                      const std::vector<Camera>& cameras, double scale,
                                      double near_z = 0.01,
                                      surface::Closure closure = surface::Closure::kOpen);

}  // namespace toonstage::appearance
