// Per-frame cost of the appearance stage (issue 5): colour projection for a 20k-vertex surface
// seen by 4 cameras, and a 1280x720 toon render + JPEG on this machine's GL (llvmpipe here).
// Each target sits beside a baseline measured in the same process:
//   projection  vs cv::projectPoints of the same vertices into the same cameras (the floor)
//   toon render vs the photo-real render of the same mesh (no outline pass)
//   JPEG        on its own
//
//   build-*/tests/bench/appearance/toonstage_appearance_bench
//       --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>

#include <map>
#include <thread>

#include "core/appearance/depth_raster.hpp"
#include "core/appearance/diffusion_contraction.hpp"
#include "core/appearance/projective_colour.hpp"
#include "core/render/frame_encode.hpp"
#include "core/render/outline_edges.hpp"
#include "core/render/toon_renderer.hpp"
#include "sim/performer/performer.hpp"

namespace ta = toonstage::appearance;
namespace tr = toonstage::render;

namespace {

const toonstage::sim::Performer& performer(int vertices) {
  static std::map<int, toonstage::sim::Performer> cache;
  auto it = cache.find(vertices);
  if (it == cache.end()) {
    toonstage::sim::PerformerOptions o;
    o.target_vertices = vertices;
    it = cache.emplace(vertices, toonstage::sim::make_performer(o)).first;
  }
  return it->second;
}

std::vector<ta::Camera> stage_cameras(int w, int h) {
  std::vector<ta::Camera> cams;
  for (int l = 0; l < 4; ++l) {
    const double a = M_PI / 2 * l + 0.4;
    cams.push_back(ta::Camera::look_at("cam" + std::to_string(l), w, h, 45.0,
                                       {3.2 * std::sin(a), 1.4, 3.2 * std::cos(a)}, {0, 0.95, 0}));
  }
  return cams;
}

struct StageCapture {
  std::vector<ta::Camera> cams;
  std::vector<cv::Mat> images, masks, depths;
  std::vector<ta::CameraObservation> views;
};

// Frames of the 4 simulated cameras at 640x480; depth maps at depth_w x depth_h.
StageCapture& capture(tr::ToonRenderer& r, const toonstage::surface::TriMesh& mesh) {
  static StageCapture c;
  if (!c.views.empty()) return c;
  c.cams = stage_cameras(640, 480);
  for (const auto& cam : c.cams) {
    cv::Mat mask;
    c.images.push_back(r.render_colour(mesh, cam, {}, {}, &mask));
    c.masks.push_back(mask);
    c.depths.push_back(r.render_depth(mesh, cam));
  }
  for (std::size_t l = 0; l < c.cams.size(); ++l)
    c.views.push_back({&c.cams[l], c.images[l], c.depths[l], c.masks[l]});
  return c;
}

tr::ToonRenderer& camera_renderer() {
  static tr::ToonRenderer r(640, 480);
  return r;
}

void BM_Baseline_CvProjectPoints_20k_x4(benchmark::State& state) {
  const auto& mesh = performer(20000).mesh;
  const auto cams = stage_cameras(640, 480);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < mesh.vertex_count(); ++i)
    pts.emplace_back(mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2));
  std::vector<cv::Point2d> out;
  for (auto _ : state) {
    for (const auto& c : cams) {
      cv::Vec3d rvec;
      cv::Rodrigues(c.R, rvec);
      cv::projectPoints(pts, rvec, c.t, c.K, c.dist, out);
      benchmark::DoNotOptimize(out.data());
    }
  }
  state.counters["vertices"] = mesh.vertex_count();
}
BENCHMARK(BM_Baseline_CvProjectPoints_20k_x4)->Unit(benchmark::kMillisecond);

// Colour projection proper: visibility against the depth maps, weights, bilinear sampling,
// running mean. Depth maps are rendered separately (next benchmark).
void BM_ColourProjection_20k_x4(benchmark::State& state) {
  const auto& mesh = performer(20000).mesh;
  auto& cap = capture(camera_renderer(), mesh);
  ta::ProjectiveColour acc(mesh.vertex_count());
  for (auto _ : state) {
    auto s = acc.add_frame(mesh.V, mesh.N, cap.views);
    benchmark::DoNotOptimize(s);
  }
  state.counters["vertices"] = mesh.vertex_count();
}
BENCHMARK(BM_ColourProjection_20k_x4)->Unit(benchmark::kMillisecond);

// The visibility input: one depth map per camera, at state.range(0) x 3/4 of it.
void BM_DepthMaps_20k_x4(benchmark::State& state) {
  const auto& mesh = performer(20000).mesh;
  const int w = static_cast<int>(state.range(0)), h = w * 3 / 4;
  tr::ToonRenderer r(w, h);
  const auto cams = stage_cameras(640, 480);
  (void)r.render_depth(mesh, cams[0]);  // a new context compiles its shaders on the first draw
  for (auto _ : state)
    for (const auto& c : cams) benchmark::DoNotOptimize(r.render_depth(mesh, c).data);
}
BENCHMARK(BM_DepthMaps_20k_x4)->Arg(320)->Arg(640)->Unit(benchmark::kMillisecond);

// The same visibility input from the CPU z-buffer (no GL context; the colour thread can run it).
// Arg 1: 1 = back faces of the closed performer culled (as the daemon does), 0 = every face.
toonstage::surface::Closure closure_arg(const benchmark::State& state,
                                        const toonstage::surface::TriMesh& mesh) {
  return state.range(1) ? toonstage::surface::closure(mesh.V, mesh.F)
                        : toonstage::surface::Closure::kOpen;
}

void BM_CpuDepthMaps_20k_x4(benchmark::State& state) {
  const auto& mesh = performer(20000).mesh;
  const int w = static_cast<int>(state.range(0)), h = w * 3 / 4;
  const auto cams = stage_cameras(640, 480);
  const auto closure = closure_arg(state, mesh);
  for (auto _ : state)
    for (const auto& c : cams)
      benchmark::DoNotOptimize(ta::rasterise_depth(mesh.V, mesh.F, c, w, h, 0.01, closure).data);
}
BENCHMARK(BM_CpuDepthMaps_20k_x4)->ArgsProduct({{320, 640}, {0, 1}})->Unit(benchmark::kMillisecond);

// The same four maps rasterised in parallel (rasterise_depths, OpenCV's pool): wall time.
void BM_CpuDepthMapsParallel_20k_x4(benchmark::State& state) {
  const auto& mesh = performer(20000).mesh;
  const auto cams = stage_cameras(640, 480);
  const double scale = static_cast<double>(state.range(0)) / 640.0;
  const auto closure = closure_arg(state, mesh);
  for (auto _ : state)
    benchmark::DoNotOptimize(ta::rasterise_depths(mesh.V, mesh.F, cams, scale, 0.01, closure));
}
BENCHMARK(BM_CpuDepthMapsParallel_20k_x4)
    ->ArgsProduct({{320, 640}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void BM_DiffusionContraction_20k(benchmark::State& state) {
  const auto& mesh = performer(20000).mesh;
  const ta::DiffusionContraction dc(mesh.F, mesh.vertex_count());
  ta::DiffusionContractionParams p;
  p.iterations = 3;
  for (auto _ : state) benchmark::DoNotOptimize(dc.apply(mesh.C, p).data());
}
BENCHMARK(BM_DiffusionContraction_20k)->Unit(benchmark::kMillisecond);

const ta::Camera& monitor_camera();

// Warmed up: llvmpipe compiles each shader variant on its first draw (tens of ms), which would
// otherwise land in whichever benchmark runs first.
tr::ToonRenderer& monitor_renderer() {
  static tr::ToonRenderer r(1280, 720);
  static const bool warm = [] {
    const auto& mesh = performer(6000).mesh;
    (void)r.render_colour(mesh, monitor_camera());
    (void)r.render_toon(mesh, monitor_camera());
    return true;
  }();
  (void)warm;
  return r;
}

const ta::Camera& monitor_camera() {
  static const auto c =
      ta::Camera::look_at("monitor", 1280, 720, 35.0, {1.8, 1.5, 3.6}, {0, 0.9, 0});
  return c;
}

// Baseline: the photo-real render of the same mesh (one pass, no outline detection).
void BM_Baseline_ColourRender_720p(benchmark::State& state) {
  const auto& mesh = performer(static_cast<int>(state.range(0))).mesh;
  auto& r = monitor_renderer();
  for (auto _ : state) benchmark::DoNotOptimize(r.render_colour(mesh, monitor_camera()).data);
  state.counters["vertices"] = mesh.vertex_count();
}
BENCHMARK(BM_Baseline_ColourRender_720p)->Arg(6000)->Arg(20000)->Unit(benchmark::kMillisecond);

// Arg 1: where the outline test runs, 0 = bands around the candidate mesh edges (the default),
// 1 = every pixel of the figure's box (the baseline), 2 = no outline.
void BM_ToonRender_720p(benchmark::State& state) {
  const auto& mesh = performer(static_cast<int>(state.range(0))).mesh;
  auto& r = monitor_renderer();
  tr::ToonParams p;
  p.beta = 0.4;
  p.outline_search =
      state.range(1) == 1 ? tr::OutlineSearch::kEveryPixel : tr::OutlineSearch::kMeshEdges;
  if (state.range(1) == 2) p.outline_width_px = 0;
  r.set_params(p);
  for (auto _ : state) benchmark::DoNotOptimize(r.render_toon(mesh, monitor_camera()).data);
  state.counters["vertices"] = mesh.vertex_count();
}
BENCHMARK(BM_ToonRender_720p)
    ->ArgsProduct({{6000, 20000}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond);

// The CPU side of the banded outline for the monitor view: candidate edges of the 6k mesh
// (contours, boundaries, creases) and the 8 px cells covering them, with their counts.
void BM_OutlineCandidates_720p(benchmark::State& state) {
  const auto& mesh = performer(6000).mesh;
  Eigen::MatrixXd uv;
  monitor_camera().project(mesh.V, uv);
  tr::OutlineEdges edges(mesh.F);
  std::size_t candidates = 0, rects = 0;
  for (auto _ : state) {
    const auto& c = edges.candidates(mesh.V, uv, tr::ToonParams{}.crease_angle_deg);
    const auto r = tr::band_rectangles(c, uv, 2.5, 1280, 720);  // default 3 px line: taps of 2
    candidates = c.size(), rects = r.size();
    benchmark::DoNotOptimize(r.data());
  }
  state.counters["edges"] = static_cast<double>(edges.edge_count());
  state.counters["candidates"] = static_cast<double>(candidates);
  state.counters["cell_runs"] = static_cast<double>(rects);
}
BENCHMARK(BM_OutlineCandidates_720p)->Unit(benchmark::kMillisecond);

void BM_Jpeg_720p(benchmark::State& state) {
  const auto& mesh = performer(6000).mesh;
  auto& r = monitor_renderer();
  const cv::Mat frame = r.render_toon(mesh, monitor_camera());
  for (auto _ : state) benchmark::DoNotOptimize(tr::encode_jpeg(frame, 80).data());
}
BENCHMARK(BM_Jpeg_720p)->Unit(benchmark::kMillisecond);

// The per-frame figure: render + JPEG of the 720p monitor frame.
void BM_ToonRenderJpeg_720p(benchmark::State& state) {
  const auto& mesh = performer(static_cast<int>(state.range(0))).mesh;
  auto& r = monitor_renderer();
  for (auto _ : state) {
    const cv::Mat frame = r.render_toon(mesh, monitor_camera());
    benchmark::DoNotOptimize(tr::encode_jpeg(frame, 80).data());
  }
  state.counters["vertices"] = mesh.vertex_count();
}
BENCHMARK(BM_ToonRenderJpeg_720p)->Arg(6000)->Arg(20000)->Unit(benchmark::kMillisecond);

// The whole figure for one frame, as the daemon does it: visibility depth maps (CPU
// z-buffer, 4 x 320x240, of the 20k surface, back faces culled) and colour projection 20k x 4 (the
// colour thread),
// and the toon render + JPEG of the 720p monitor frame of the 6k mesh (the render thread).
// Arg 0: one after the other on one thread; Arg 1: the colour work on a second thread while
// the render runs, as in the daemon (wall time until both are done).
void BM_AppearanceFrame(benchmark::State& state) {
  const auto& surface = performer(20000).mesh;
  const auto& figure = performer(6000).mesh;
  auto& cap = capture(camera_renderer(), surface);
  auto& r = monitor_renderer();
  tr::ToonParams p;
  p.beta = 0.4;
  r.set_params(p);
  ta::ProjectiveColour acc(surface.vertex_count());
  const auto closure = toonstage::surface::closure(surface.V, surface.F);
  std::vector<ta::CameraObservation> views = cap.views;
  auto colour = [&] {
    const auto depths = ta::rasterise_depths(surface.V, surface.F, cap.cams, 0.5, 0.01, closure);
    for (std::size_t l = 0; l < views.size(); ++l) views[l].depth = depths[l];
    benchmark::DoNotOptimize(acc.add_frame(surface.V, surface.N, views));
  };
  auto render = [&] {
    const cv::Mat frame = r.render_toon(figure, monitor_camera());
    benchmark::DoNotOptimize(tr::encode_jpeg(frame, 80).data());
  };
  const bool concurrent = state.range(0) == 1;
  for (auto _ : state) {
    if (concurrent) {
      std::thread t(colour);
      render();
      t.join();
    } else {
      colour();
      render();
    }
  }
}
BENCHMARK(BM_AppearanceFrame)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
