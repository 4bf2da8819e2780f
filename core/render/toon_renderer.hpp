#pragma once
// The toon renderer of paper §4.2 (OpenGL ES 3 through headless EGL), and the photo-real and
// depth renders the simulated cameras and the projective-colour visibility test use.
//
// Per pixel: tau = (1 - beta) * toonmap[n·ℓ] + beta * sigma, with sigma the per-vertex colour
// (TriMesh::C, linear RGB, shown sRGB-encoded) interpolated over the triangle, one directional
// light, and thick outlines at silhouettes, depth discontinuities and creases found in a
// screen-space pass over normals and depth (cheaper on llvmpipe than an inverted hull: it costs
// pixels, not triangles), run only near the mesh edges where a line can appear.
//
// A closed mesh with consistently wound faces (every edge shared by two faces running it in
// opposite directions) has its back faces culled in every render: they are hidden from any
// camera outside the mesh, and on llvmpipe drawing them cost 40 % of a frame. A camera inside
// such a mesh sees through it; open or inconsistently wound meshes are drawn two-sided.
//
// Projection follows the appearance::Camera exactly (pinhole K, R, t and its lens distortion,
// applied per vertex), so a render is registered with that camera's real frames and with
// Camera::project(). A camera whose image size differs from the renderer's is scaled to it.
//
// Threads: each ToonRenderer owns an EGL context, bound to the calling thread for the duration
// of each call and released afterwards, so a renderer may be created on one thread (a factory)
// and used on another (a camera's capture thread). Calls on one renderer must not overlap: use it
// from one thread at a time, and one renderer per thread for concurrency (several renderers on
// several threads run in parallel). Do not call it while the calling thread has another GL
// context of its own current: the call leaves no context current.
#include <opencv2/core.hpp>

#include <memory>
#include <string>

#include "core/appearance/camera.hpp"
#include "core/render/toon_map.hpp"
#include "core/surface/mesh.hpp"

namespace toonstage::render {

// Where the light direction is expressed: relative to the viewing camera (a "headlight" that
// keeps every view readable) or fixed in the world.
enum class LightSpace { kCamera, kWorld };

// Where the outline test runs. kMeshEdges: in thin bands around the mesh edges where an outline
// can appear (contours, boundaries, creases; see outline_edges.hpp), several times cheaper on a
// software rasteriser. kEveryPixel: at every pixel of the figure's screen box, which also finds
// lines where parts of the surface intersect. Frames the edge bands cannot serve (geometry at
// or behind the near plane, a tilted-sensor lens model) are searched at every pixel.
enum class OutlineSearch { kMeshEdges, kEveryPixel };

struct ToonParams {
  double beta = 0.0;  // [0, 1]: 0 = pure toon map, 1 = pure video colour
  ToonMap toon_map = default_toon_map();
  // Direction TOWARDS the light (normalised internally). In camera space (x right, y down,
  // z forward) the default comes from upper left, in front of the figure.
  cv::Vec3d light_dir{-0.35, -0.55, -0.75};
  LightSpace light_space = LightSpace::kCamera;
  double outline_width_px = 3.0;   // 0 disables outlines; at most 16
  double crease_angle_deg = 55.0;  // facet-normal jump that draws a crease line
  double depth_jump = 0.06;        // relative depth step (of the nearer depth) that draws a line
  cv::Vec3b outline_rgb{0, 0, 0};
  OutlineSearch outline_search = OutlineSearch::kMeshEdges;
  cv::Vec3b background_rgb{255, 255, 255};  // used when no background frame is given
};

struct ColourParams {
  // 0 = albedo only (a matte, evenly lit studio), 1 = Lambert shading with `light_dir`.
  double shading = 0.0;
  double ambient = 0.35;               // share of light that is non-directional when shading > 0
  cv::Vec3d light_dir{0.3, 1.0, 0.4};  // world space, towards the light
  cv::Vec3b background_rgb{40, 40, 40};
};

class ToonRenderer {
 public:
  // A renderer for width x height output frames. Throws toonstage::Error when no OpenGL ES 3
  // context is available or the driver lacks float render targets.
  ToonRenderer(int width, int height);
  ~ToonRenderer();
  ToonRenderer(const ToonRenderer&) = delete;
  ToonRenderer& operator=(const ToonRenderer&) = delete;

  int width() const;
  int height() const;
  std::string gl_renderer() const;  // GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"

  // Live parameters (beta, toon map, light, outline). Cheap: it stores them and re-uploads the
  // 1D toon map texture only when the map changed. Throws toonstage::Error on values out of
  // range (beta outside [0,1], outline width outside [0,16], empty toon map).
  void set_params(const ToonParams& params);
  const ToonParams& params() const;

  // Toon frame of `mesh` (V, F; N computed if absent; C used for sigma, grey if absent) seen by
  // `camera`, composited over `background` (CV_8UC3 BGR or CV_8UC1, any size: stretched to the
  // output; e.g. the camera's live frame) or over params().background_rgb. Returns CV_8UC3 BGR
  // width x height. `mask`, if given, receives CV_8UC1 255 where the figure or its outline is.
  cv::Mat render_toon(const surface::TriMesh& mesh, const appearance::Camera& camera,
                      const cv::Mat& background = {}, cv::Mat* mask = nullptr);
  cv::Mat render_toon(const surface::TriMesh& mesh, const appearance::Camera& camera,
                      const ToonParams& params, const cv::Mat& background = {},
                      cv::Mat* mask = nullptr);

  // Photo-real frame for simulated cameras: the albedo C (linear RGB, written sRGB-encoded)
  // optionally Lambert-shaded, no outlines. `mask` receives the figure's matte (CV_8UC1).
  cv::Mat render_colour(const surface::TriMesh& mesh, const appearance::Camera& camera,
                        const ColourParams& params = {}, const cv::Mat& background = {},
                        cv::Mat* mask = nullptr);

  // Camera-space depth z (metres along the optical axis) per pixel, CV_32FC1 width x height,
  // +infinity where no surface is. For visibility tests against Camera::project().
  cv::Mat render_depth(const surface::TriMesh& mesh, const appearance::Camera& camera);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace toonstage::render
