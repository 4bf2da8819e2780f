// toonstage gallery CLIP... -o DIR: the paper's figures, reproduced on real clips with the
// project's own code (issue 17 item 1). Every picture carries its numbers under it, and
// DIR/gallery.json and DIR/index.md list them.
//   stretch  (Fig. 2/3)  per clip: the original poses translucent and the stretched poses solid,
//                        superposed at several instants, front and side views. BVH and C3D go
//                        through core/stretch/stretch_clip (the `toonstage stretch` drivers; C3D
//                        through the marker solve);
//   filter              the first clip: one joint's vertical trajectory, original and cartoon-
//                        filtered, anticipation before and follow-through after the fastest move
//                        marked, review and live mode;
//   cage     (Fig. 8)   with --surface SEQ (e.g. from `toonstage skin performer CLIP -o SEQ`):
//                        the cage and surface before and after the cage filter (core/surface);
//   toon     (Fig. 12)  the performer's toon look at beta 0, 0.35, 0.7, with and without outlines.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/appearance/camera.hpp"
#include "core/appearance/diffusion_contraction.hpp"
#include "core/common/error.hpp"
#include "core/filter/cartoon_filter.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "core/motion/marker_set.hpp"
#include "core/render/capsule_mesh.hpp"
#include "core/render/caption.hpp"
#include "core/render/layer_composite.hpp"
#include "core/render/line_plot.hpp"
#include "core/render/toon_map.hpp"
#include "core/render/toon_renderer.hpp"
#include "core/stretch/stretch_clip.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/cage_filter.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mesh.hpp"
#include "core/surface/mesh_io.hpp"
#include "firmware-host/cli/command.hpp"
#include "sim/performer/performer.hpp"

namespace fs = std::filesystem;
namespace mo = toonstage::motion;
namespace ta = toonstage::appearance;
namespace tf = toonstage::filter;
namespace tr = toonstage::render;
namespace ts = toonstage::stretch;
namespace su = toonstage::surface;
using json = nlohmann::ordered_json;

namespace {

const ts::StretchParams kDefaults{};

struct Options {
  std::vector<std::string> clips;
  std::string output, surface, cage, bind, marker_set, joint = "Hips";
  double regularisation = 1e-6;
  std::string figures = "stretch,filter,cage,toon";
  double sigma = kDefaults.filter.sigma_s;
  double amplitude = kDefaults.filter.amplitude;
  double elongation_gain = kDefaults.elongation.gain;
  int instants = 5, frames = 0, width = 480, height = 360;
  bool append = false;
};

// Display colours (linear RGB for the meshes): the original in blue, the result in red.
const Eigen::Vector3f kOriginal(0.03f, 0.16f, 0.85f), kResult(0.80f, 0.06f, 0.03f);
constexpr double kGhostOpacity = 0.5;

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// A clip through the §3 stylizer, and the rotation that turns its positions Y-up for display.
struct Stylized {
  std::string name;
  mo::Skeleton skeleton;
  double rate = 0;
  ts::StretchResult result;
  Eigen::Matrix3d to_display = Eigen::Matrix3d::Identity();
  std::string up = "+y";
};

Eigen::MatrixX3d display(const Eigen::MatrixX3d& p, const Eigen::Matrix3d& R) {
  return p * R.transpose();
}

// A C3D's vertical axis: the one the first frame's pose spans most (a performer is taller than
// wide), pointing away from the floor (lab frames put the floor at 0, the body above it). C3D
// files differ: Vicon and Qualisys are Z-up, c3d.org's Dance is X-up.
Eigen::Matrix3d up_to_y(const Eigen::MatrixX3d& pose, std::string* name) {
  const Eigen::Vector3d span = pose.colwise().maxCoeff() - pose.colwise().minCoeff();
  int axis = 0;
  span.maxCoeff(&axis);
  const double sign = pose.col(axis).mean() >= 0 ? 1.0 : -1.0;
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  up(axis) = sign;
  *name = std::string(sign > 0 ? "+" : "-") + "xyz"[axis];
  return Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

ts::StretchParams stretch_params(const Options& o, tf::FilterMode mode) {
  ts::StretchParams p;
  p.filter.sigma_s = o.sigma;
  p.filter.amplitude = o.amplitude;
  p.filter.mode = mode;
  p.elongation.enabled = o.elongation_gain > 0;
  p.elongation.gain = o.elongation_gain;
  return p;
}

Stylized stylize(const Options& o, const std::string& path, tf::FilterMode mode) {
  Stylized s;
  s.name = fs::path(path).filename().string();
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const ts::StretchParams p = stretch_params(o, mode);
  if (ext == ".bvh") {
    mo::MotionClip clip = mo::read_bvh(path);
    if (o.frames > 0 && o.frames < clip.frame_count())
      clip.channels = clip.channels.topRows(o.frames).eval();
    tf::validate(p.filter, clip.rate());
    s.skeleton = clip.skeleton;
    s.rate = clip.rate();
    s.result = ts::stretch_clip(clip, p);
  } else if (ext == ".c3d") {
    mo::C3dFile c = mo::read_c3d(path);
    if (o.frames > 0 && o.frames < c.frame_count()) {  // the first frames only, as for a BVH
      c.points = c.points.topRows(o.frames).eval();
      c.residuals = c.residuals.topRows(o.frames).eval();
      c.valid = c.valid.topRows(o.frames).eval();
    }
    const mo::MarkerSet set =
        o.marker_set.empty() ? mo::cmu31_marker_set() : mo::load_marker_set(o.marker_set);
    ts::MarkerStretch m = ts::stretch_markers(c, set, p);
    s.skeleton = m.clip.skeleton;
    s.rate = c.rate;
    s.result = std::move(m.result);
    s.to_display = up_to_y(s.result.original.front(), &s.up);
  } else {
    throw toonstage::Error(path + ": expected a .bvh or .c3d clip");
  }
  return s;
}

struct Ratio {
  double min = 1, max = 1;
};
Ratio bone_ratio(const Eigen::MatrixX3d& p, const Eigen::MatrixX3d& q,
                 const std::vector<std::pair<int, int>>& bones) {
  Ratio r{1e300, -1e300};
  for (const auto& [a, b] : bones) {
    const double l0 = (p.row(a) - p.row(b)).norm();
    if (l0 < 1e-9) continue;
    const double l = (q.row(a) - q.row(b)).norm() / l0;
    r.min = std::min(r.min, l), r.max = std::max(r.max, l);
  }
  if (r.max < 0) r = {1, 1};
  return r;
}

// Bounding box of point sets, rows 0 (min) and 1 (max).
struct Box {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  void add(const Eigen::MatrixXd& P) {
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      lo = lo.cwiseMin(P.row(i).transpose());
      hi = hi.cwiseMax(P.row(i).transpose());
    }
  }
};

// A camera at `dir` (unit, from the box's centre) framing the whole box.
ta::Camera framing_camera(const Box& box, const Eigen::Vector3d& dir, int w, int h,
                          double fov_deg = 24) {
  const Eigen::Vector3d c = 0.5 * (box.lo + box.hi);
  const double radius = std::max(0.5 * (box.hi - box.lo).norm(), 1e-6);
  const double vf = fov_deg * M_PI / 180, hf = 2 * std::atan(std::tan(vf / 2) * w / h);
  // Extents across the view: project the box's half sizes onto the camera's right and up axes.
  const Eigen::Vector3d up(0, 1, 0);
  const Eigen::Vector3d right = up.cross(dir).normalized();
  const Eigen::Vector3d half = 0.5 * (box.hi - box.lo);
  auto extent = [&](const Eigen::Vector3d& axis) {
    return half.cwiseProduct(axis).cwiseAbs().sum();
  };
  const double need = std::max(extent(right) / std::tan(hf / 2), extent(up) / std::tan(vf / 2));
  const double dist = 1.12 * need + extent(dir) + 0.05 * radius;
  const Eigen::Vector3d eye = c + dist * dir;
  return ta::Camera::look_at("gallery", w, h, fov_deg, {eye.x(), eye.y(), eye.z()},
                             {c.x(), c.y(), c.z()});
}

tr::ToonParams figure_params() {
  // Grey steps under the figure colour: shaded, and the two figures keep their hues.
  const std::array<std::array<int, 3>, 4> greys{
      {{70, 70, 70}, {140, 140, 140}, {195, 195, 195}, {235, 235, 235}}};
  tr::ToonParams p;
  p.toon_map = tr::make_toon_map(greys, "greys");
  p.beta = 0.55;
  p.outline_width_px = 2;
  return p;
}

void append(su::TriMesh& a, const su::TriMesh& b) {
  if (a.V.rows() == 0) {
    a = b;
    return;
  }
  const auto n = a.V.rows();
  su::TriMesh m;
  m.V.resize(n + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.N.resize(n + b.N.rows(), 3);
  m.N << a.N, b.N;
  m.C.resize(n + b.C.rows(), 3);
  m.C << a.C, b.C;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + static_cast<int>(n)).matrix();
  a = std::move(m);
}

// Several poses (each #J by 3) as one capsule mesh.
su::TriMesh poses_mesh(const std::vector<Eigen::MatrixX3d>& poses,
                       const std::vector<std::pair<int, int>>& bones, double radius,
                       const Eigen::Vector3f& colour) {
  su::TriMesh m;
  tr::CapsuleStyle st;
  st.radius = radius;
  st.ball_scale = 1.2;
  st.colour = colour;
  for (const auto& p : poses) append(m, tr::capsule_mesh(p, bones, st));
  return m;
}

// The ghost (translucent) on white, the solid over it: where they differ both show, where they
// coincide the solid does.
cv::Mat superpose(tr::ToonRenderer& r, const su::TriMesh& ghost, const su::TriMesh& solid,
                  const ta::Camera& cam, const tr::ToonParams& params) {
  cv::Mat ghost_mask, solid_mask;
  tr::ToonParams ghost_params = params;
  ghost_params.beta = std::max(params.beta, 0.85);  // mostly its own colour: reads as "the other"
  const cv::Mat g = r.render_toon(ghost, cam, ghost_params, {}, &ghost_mask);
  const cv::Mat s = r.render_toon(solid, cam, params, {}, &solid_mask);
  cv::Mat canvas(g.size(), CV_8UC3, cv::Scalar(255, 255, 255));
  tr::composite_layer(canvas, g, ghost_mask, kGhostOpacity);
  tr::composite_layer(canvas, s, solid_mask, 1.0);
  return canvas;
}

void write_png(const cv::Mat& img, const fs::path& file) {
  if (!cv::imwrite(file.string(), img, {cv::IMWRITE_PNG_COMPRESSION, 9}))
    throw toonstage::Error("cannot write " + file.string());
}

cv::Mat hconcat(const std::vector<cv::Mat>& panels) {
  cv::Mat out;
  cv::hconcat(panels, out);
  return out;
}

struct Gallery {
  fs::path dir;
  json figures = json::array();
  void add(const std::string& file, const std::string& title, const std::vector<std::string>& lines,
           json numbers) {
    numbers["file"] = file;
    numbers["title"] = title;
    numbers["caption"] = lines;
    // A figure made again (an --append run) replaces its earlier version.
    for (auto it = figures.begin(); it != figures.end(); ++it)
      if ((*it)["file"] == file) {
        *it = numbers;
        return;
      }
    figures.push_back(numbers);
  }
};

std::string clip_stem(const std::string& name) {
  return fs::path(name).stem().string();
}

// Fig. 2/3: instants where the clip stretches most, one per stretch of the clip.
void stretch_figure(const Options& o, const Stylized& s, Gallery& g) {
  const auto& R = s.result;
  const int n = static_cast<int>(R.stretched.size());
  if (n == 0) throw toonstage::Error(s.name + ": no frames");
  const auto bones = s.skeleton.bones();
  std::vector<Ratio> ratio(static_cast<std::size_t>(n));
  for (int t = 0; t < n; ++t)
    ratio[static_cast<std::size_t>(t)] = bone_ratio(
        R.original[static_cast<std::size_t>(t)], R.stretched[static_cast<std::size_t>(t)], bones);
  // Instants away from the clip's ends when it is long enough: within a lookahead of an end the
  // filter sees the reflected boundary (and a cgspeed CMU clip's first frame is its T-pose, a
  // step the filter exaggerates), which is not the motion's own stretch.
  const int edge = 4 * R.stats.lookahead_frames < n ? R.stats.lookahead_frames + 1 : 0;
  const int span = n - 2 * edge;
  const int k = std::min(o.instants, span);
  std::vector<int> picks;
  for (int i = 0; i < k; ++i) {
    // The central 60 % of each stretch of the clip, so two picks never sit side by side.
    const int s0 = edge + span * i / k, s1 = std::max(s0 + 1, edge + span * (i + 1) / k);
    const int a = s0 + (s1 - s0) / 5, b = std::max(a + 1, s1 - (s1 - s0) / 5);
    int best = a;
    double dev = -1;
    for (int t = a; t < b; ++t) {
      const auto& r = ratio[static_cast<std::size_t>(t)];
      const double d = std::max(r.max - 1, 1 - r.min);
      if (d > dev) dev = d, best = t;
    }
    picks.push_back(best);
  }
  Box first;
  first.add(R.original[static_cast<std::size_t>(picks.front())]);
  const double height = std::max((first.hi - first.lo).maxCoeff(), 1e-6);
  const double radius = 0.014 * height;
  tr::ToonRenderer r(2 * o.width, o.height);
  const tr::ToonParams params = figure_params();
  // One row per view, the instants left to right in time, each centred on its original root so
  // that a jump in place does not pile its poses up (a walk's travel is taken out too).
  auto view = [&](const Eigen::Vector3d& dir) {
    const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(dir).normalized();
    std::vector<Eigen::MatrixX3d> orig, str;
    double spacing = 0;
    for (const int t : picks) {
      Eigen::MatrixX3d p = display(R.original[static_cast<std::size_t>(t)], s.to_display);
      Eigen::MatrixX3d q = display(R.stretched[static_cast<std::size_t>(t)], s.to_display);
      Eigen::RowVector3d root = p.row(0);
      root.y() = 0;
      p.rowwise() -= root, q.rowwise() -= root;
      for (const auto* m : {&p, &q}) {
        const Eigen::VectorXd across = *m * right;
        spacing = std::max(spacing, across.maxCoeff() - across.minCoeff());
      }
      orig.push_back(std::move(p)), str.push_back(std::move(q));
    }
    spacing = std::max(spacing, 0.35 * height) + 0.12 * height;
    Box box;
    for (std::size_t i = 0; i < orig.size(); ++i) {
      const Eigen::RowVector3d shift = (static_cast<double>(i) * spacing) * right.transpose();
      orig[i].rowwise() += shift, str[i].rowwise() += shift;
      box.add(orig[i]), box.add(str[i]);
    }
    // Room below the feet for each instant's numbers.
    box.lo.y() -= 0.12 * height;
    const ta::Camera cam = framing_camera(box, dir, 2 * o.width, o.height);
    cv::Mat img = superpose(r, poses_mesh(orig, bones, radius, kOriginal),
                            poses_mesh(str, bones, radius, kResult), cam, params);
    for (std::size_t i = 0; i < orig.size(); ++i) {
      const auto& rr = ratio[static_cast<std::size_t>(picks[i])];
      const Eigen::Vector3d c = orig[i].colwise().mean().transpose();
      const double feet = std::min(orig[i].col(1).minCoeff(), str[i].col(1).minCoeff());
      const cv::Point2d at = cam.project({c.x(), feet - 0.02 * height, c.z()});
      const std::string text =
          "f" + std::to_string(picks[i]) + " " + fmt("%.2f", rr.min) + "-" + fmt("%.2f", rr.max);
      const int w = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, 0.38, 1, nullptr).width;
      tr::draw_label(img, text,
                     {std::clamp(static_cast<int>(at.x) - w / 2, 0, img.cols - w - 8),
                      std::clamp(static_cast<int>(at.y), 0, img.rows - 18)},
                     0.38);
    }
    return img;
  };
  cv::Mat front = view({0, 0, 1});
  cv::Mat side = view({1, 0, 0});
  tr::draw_label(front, "front (+Z); under each pose: frame, bone ratio min-max", {6, 6});
  tr::draw_label(side, "side (+X)", {6, 6});

  const auto& st = R.stats;
  std::ostringstream frames, per;
  for (std::size_t i = 0; i < picks.size(); ++i) {
    const auto& rr = ratio[static_cast<std::size_t>(picks[i])];
    frames << (i ? ", " : "") << picks[i];
    per << (i ? "  " : "") << fmt("%.2f", rr.min) << "-" << fmt("%.2f", rr.max);
  }
  const double la_ms = 1000.0 * st.lookahead_frames / s.rate;
  std::vector<std::string> lines = {
      s.name + ": original translucent blue, stretched solid red; frames " + frames.str() + " of " +
          std::to_string(n) + " (" + fmt("%.4g", s.rate) + " Hz)",
      "sigma " + fmt("%.3f", o.sigma) + " s   A " + fmt("%.2f", o.amplitude) +
          "   review   lookahead " + std::to_string(st.lookahead_frames) + " frames (" +
          fmt("%.1f", la_ms) + " ms)   elongation gain " + fmt("%.3g", o.elongation_gain) + " s",
      "bone ratio over the whole clip (ends included) min " + fmt("%.3f", st.bone_ratio_min) +
          "  max " + fmt("%.3f", st.bone_ratio_max) + "   at the instants (min-max): " + per.str()};
  const std::string file = "stretch_" + clip_stem(s.name) + ".png";
  cv::Mat both;
  cv::vconcat(std::vector<cv::Mat>{front, side}, both);
  write_png(tr::with_caption(both, lines), g.dir / file);
  json inst = json::array();
  for (const int t : picks) {
    const auto& rr = ratio[static_cast<std::size_t>(t)];
    inst.push_back({{"frame", t}, {"bone_ratio_min", rr.min}, {"bone_ratio_max", rr.max}});
  }
  g.add(file, "Fig. 2/3 style: " + s.name + ", original and stretched poses", lines,
        {{"kind", "stretch"},
         {"clip", s.name},
         {"rate_hz", s.rate},
         {"up_axis", s.up},
         {"frames", n},
         {"end_frames_skipped", edge},
         {"sigma_s", o.sigma},
         {"amplitude", o.amplitude},
         {"mode", "review"},
         {"elongation_gain_s", o.elongation_gain},
         {"lookahead_frames", st.lookahead_frames},
         {"lookahead_ms", la_ms},
         {"bone_ratio_min", st.bone_ratio_min},
         {"bone_ratio_max", st.bone_ratio_max},
         {"views", {"front", "side"}},
         {"colours", {{"original", "translucent blue"}, {"stretched", "solid red"}}},
         {"instants", inst}});
}

// The cartoon filter on one joint's vertical trajectory, review and live.
void filter_figure(const Options& o, const std::string& path, const Stylized& review, Gallery& g) {
  const Stylized live = stylize(o, path, tf::FilterMode::kLive);
  int j = review.skeleton.find(o.joint);
  if (j < 0) j = 0;
  const std::string joint = review.skeleton.joint(j).name;
  const int n = static_cast<int>(review.result.original.size());
  if (n < 8) throw toonstage::Error(review.name + ": too short for the filter figure");
  auto vertical = [&](const std::vector<Eigen::MatrixX3d>& P) {
    std::vector<double> y(static_cast<std::size_t>(n));
    for (int t = 0; t < n; ++t)
      y[static_cast<std::size_t>(t)] =
          display(P[static_cast<std::size_t>(t)], review.to_display)(j, 1);
    return y;
  };
  const std::vector<double> y0 = vertical(review.result.original);
  std::vector<double> time(static_cast<std::size_t>(n));
  for (int t = 0; t < n; ++t) time[static_cast<std::size_t>(t)] = t / review.rate;
  // The fastest move of the original (central differences), away from the clip's ends.
  int fast = 1;
  double speed = 0;
  for (int t = 1; t + 1 < n; ++t) {
    const double v = (y0[static_cast<std::size_t>(t + 1)] - y0[static_cast<std::size_t>(t - 1)]) *
                     review.rate / 2;
    if (std::abs(v) > std::abs(speed)) speed = v, fast = t;
  }
  const double dir = speed >= 0 ? 1.0 : -1.0;
  tf::CartoonFilterParams fp = stretch_params(o, tf::FilterMode::kReview).filter;
  const int window = 2 * tf::kernel_radius(fp, review.rate);
  const int a0 = std::max(0, fast - window), a1 = std::min(n - 1, fast + window);
  // Top: the trajectory as it looks (original, review and live). Bottom: what the filter adds,
  // filtered - original, around the fastest move, with the anticipation before and the
  // follow-through after it marked: a few percent of the move, invisible at the top's scale.
  tr::LinePlot whole, added;
  whole.title = review.name + ": " + joint + " height (file units)";
  whole.x_label = "time (s)";
  whole.legend = tr::LegendCorner::kTopRight;
  whole.series.push_back({time, y0, cv::Scalar(150, 150, 150), 3, "original"});
  whole.x_lines.push_back(time[static_cast<std::size_t>(fast)]);
  whole.x_bands.emplace_back(time[static_cast<std::size_t>(a0)],
                             time[static_cast<std::size_t>(a1)]);
  added.title = "filtered - original around the fastest move (dashed; the shaded span above)";
  added.x_label = "time (s)";
  added.legend = tr::LegendCorner::kBottomLeft;
  added.x_lines.push_back(time[static_cast<std::size_t>(fast)]);
  {
    const std::vector<double> tz = {time[static_cast<std::size_t>(a0)],
                                    time[static_cast<std::size_t>(a1)]};
    added.series.push_back({tz, {0.0, 0.0}, cv::Scalar(190, 190, 190), 1, ""});
  }
  json modes = json::array();
  std::vector<std::string> lines;
  for (const Stylized* s : {&review, &live}) {
    const bool is_live = s == &live;
    const cv::Scalar colour = is_live ? cv::Scalar(0, 140, 255) : cv::Scalar(200, 60, 20);
    const std::vector<double> yf = vertical(s->result.filtered);
    // Anticipation: the filtered curve's largest step against the move before it; follow-through:
    // its largest step past the original after it.
    int ant = fast, fol = fast;
    double ant_d = 0, fol_d = 0;
    for (int t = a0; t <= fast; ++t) {
      const double d = dir * (yf[static_cast<std::size_t>(t)] - y0[static_cast<std::size_t>(t)]);
      if (d < ant_d) ant_d = d, ant = t;
    }
    for (int t = fast; t <= a1; ++t) {
      const double d = dir * (yf[static_cast<std::size_t>(t)] - y0[static_cast<std::size_t>(t)]);
      if (d > fol_d) fol_d = d, fol = t;
    }
    const int la = s->result.stats.lookahead_frames;
    const double la_ms = 1000.0 * la / s->rate;
    const std::string mode = is_live ? "live" : "review";
    // Bone ratios away from the clip's ends (the review kernel's reach), beside the whole clip's.
    Ratio inner{1e300, -1e300};
    const int edge = review.result.stats.lookahead_frames + 1;
    const auto bones = s->skeleton.bones();
    for (int t = edge; t < n - edge; ++t) {
      const Ratio r = bone_ratio(s->result.original[static_cast<std::size_t>(t)],
                                 s->result.stretched[static_cast<std::size_t>(t)], bones);
      inner.min = std::min(inner.min, r.min), inner.max = std::max(inner.max, r.max);
    }
    if (inner.max < 0) inner = {1, 1};
    const std::string label =
        mode + ", lookahead " + std::to_string(la) + " frames (" + fmt("%.1f", la_ms) + " ms)";
    whole.series.push_back({time, yf, colour, 2, label});
    std::vector<double> tw, dw;
    for (int t = a0; t <= a1; ++t) {
      tw.push_back(time[static_cast<std::size_t>(t)]);
      dw.push_back(yf[static_cast<std::size_t>(t)] - y0[static_cast<std::size_t>(t)]);
    }
    added.series.push_back({tw, dw, colour, 2, label});
    auto diff = [&](int t) {
      return yf[static_cast<std::size_t>(t)] - y0[static_cast<std::size_t>(t)];
    };
    added.marks.push_back({time[static_cast<std::size_t>(ant)], diff(ant),
                           mode + " anticipation " + fmt("%.3g", -ant_d), colour});
    added.marks.push_back({time[static_cast<std::size_t>(fol)], diff(fol),
                           mode + " follow-through " + fmt("%.3g", fol_d), colour});
    modes.push_back({{"mode", mode},
                     {"lookahead_frames", la},
                     {"lookahead_ms", la_ms},
                     {"anticipation_frame", ant},
                     {"anticipation", -ant_d},
                     {"follow_through_frame", fol},
                     {"follow_through", fol_d},
                     {"bone_ratio_min", s->result.stats.bone_ratio_min},
                     {"bone_ratio_max", s->result.stats.bone_ratio_max},
                     {"bone_ratio_min_away_from_ends", inner.min},
                     {"bone_ratio_max_away_from_ends", inner.max}});
    lines.push_back(std::string(is_live ? "live  " : "review") + ": lookahead " +
                    std::to_string(la) + " frames (" + fmt("%.1f", la_ms) + " ms), anticipation " +
                    fmt("%.3g", -ant_d) + " at t " + fmt("%.3f", ant / s->rate) +
                    " s, follow-through " + fmt("%.3g", fol_d) + " at t " +
                    fmt("%.3f", fol / s->rate) + " s; bone ratio " + fmt("%.3f", inner.min) + "-" +
                    fmt("%.3f", inner.max) + " away from the ends, " +
                    fmt("%.3f", s->result.stats.bone_ratio_min) + "-" +
                    fmt("%.3f", s->result.stats.bone_ratio_max) + " over the whole clip");
  }
  const std::vector<cv::Mat> panels = {tr::draw_plot(whole, 2 * o.width, 300),
                                       tr::draw_plot(added, 2 * o.width, 300)};
  lines.insert(lines.begin(), review.name + ", joint " + joint + " (height, file units): sigma " +
                                  fmt("%.3f", o.sigma) + " s   A " + fmt("%.2f", o.amplitude) +
                                  "   fastest move at t " + fmt("%.3f", fast / review.rate) +
                                  " s (" + fmt("%.3g", speed) +
                                  " units/s, dashed), shaded: +-2 kernel radii");
  cv::Mat img;
  cv::vconcat(panels, img);
  const std::string file = "filter_" + clip_stem(review.name) + ".png";
  write_png(tr::with_caption(img, lines), g.dir / file);
  g.add(file, "The cartoon filter on one joint's trajectory: " + joint + ", " + review.name, lines,
        {{"kind", "filter"},
         {"clip", review.name},
         {"joint", joint},
         {"sigma_s", o.sigma},
         {"amplitude", o.amplitude},
         {"fastest_frame", fast},
         {"fastest_speed", speed},
         {"modes", modes}});
}

double sequence_rate(const fs::path& dir) {
  std::ifstream in(dir / "sequence.json");
  const auto j = json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.contains("rate_hz") || !j["rate_hz"].is_number())
    throw toonstage::Error((dir / "sequence.json").string() +
                           ": no rate_hz (make the sequence with `toonstage skin`)");
  return j["rate_hz"].get<double>();
}

su::TriMesh with_colour(su::TriMesh m, const Eigen::Vector3f& c) {
  m.C = c.transpose().replicate(m.V.rows(), 1);
  if (m.N.rows() != m.V.rows()) m.N = su::vertex_normals(m.V, m.F);
  return m;
}

su::TriMesh cage_lines(const su::TriMesh& cage, const Eigen::MatrixXd& handles, double radius,
                       const Eigen::Vector3f& colour) {
  std::set<std::pair<int, int>> edges;
  for (int f = 0; f < cage.F.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = cage.F(f, c), b = cage.F(f, (c + 1) % 3);
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  const std::vector<std::pair<int, int>> segs(edges.begin(), edges.end());
  tr::CapsuleStyle st;
  st.radius = radius;
  st.ball_scale = 1.6;
  st.sides = 6;
  st.colour = colour;
  return tr::capsule_mesh(handles, segs, st);
}

// Fig. 8: the captured surface and its fitted cage, and both after the cage filter.
int cage_figure(const Options& o, Gallery& g, su::TriMesh* posed, std::string* pose_note) {
  const fs::path dir(o.surface);
  const double rate = sequence_rate(dir);
  su::MeshSequenceReader seq(dir);
  const int count = o.frames > 0 ? std::min(o.frames, seq.frame_count()) : seq.frame_count();
  std::vector<su::TriMesh> in;
  for (int i = 0; i < count; ++i) in.push_back(seq.read(i));
  // The bind pose: the template's rest pose the cage was made for (skin --write-rest), else the
  // first frame; the cage: a file (skin --write-cage: the humanoid cage), else a box.
  const su::TriMesh bind = o.bind.empty() ? in.front() : su::read_mesh(o.bind);
  if (bind.V.rows() != in.front().V.rows() || bind.F != in.front().F)
    throw toonstage::Error(o.bind + ": the bind mesh's vertices/faces differ from the sequence's");
  const auto b = su::bounds(bind.V);
  const su::TriMesh cage =
      o.cage.empty() ? su::make_box_cage(bind.V, 0.02 * (b.row(1) - b.row(0)).maxCoeff(), {4, 8, 3})
                     : su::read_mesh(o.cage);
  const auto check = su::check_cage(cage, bind.V);
  if (!check.ok())
    throw toonstage::Error("the cage does not enclose the bind mesh: " + check.summary());
  su::HarmonicOptions ho;
  ho.resolution = 40;
  const su::CageWeights W = su::reduce_weights(su::harmonic_coordinates(cage, bind.V, ho), 16);
  su::CageFilterParams p;
  p.filter.sigma_s = o.sigma;
  p.filter.amplitude = o.amplitude;
  p.regularisation = o.regularisation;
  su::CageFilter filter(W, cage.V, rate, p);
  std::vector<Eigen::MatrixXd> fitted(in.size()), out_v(in.size()), out_c(in.size());
  double residual_max = 0;
  Eigen::MatrixXd v;
  auto take = [&] {
    const auto t = static_cast<std::size_t>(filter.output_frame());
    if (t < out_v.size()) out_v[t] = v, out_c[t] = filter.filtered_handles();
  };
  for (std::size_t t = 0; t < in.size(); ++t) {
    const bool ready = filter.push(in[t].V, v);
    fitted[t] = filter.fitted_handles();
    residual_max = std::max(residual_max, filter.last_residual());
    if (ready) take();
  }
  while (filter.drain(v)) take();
  // The frame the filter changes most.
  std::size_t best = 0;
  double best_mean = -1, best_max = 0;
  for (std::size_t t = 0; t < in.size(); ++t) {
    if (out_v[t].rows() == 0) continue;
    const Eigen::VectorXd d = (out_v[t] - in[t].V).rowwise().norm();
    if (d.mean() > best_mean) best_mean = d.mean(), best_max = d.maxCoeff(), best = t;
  }
  su::TriMesh after_mesh = in[best];
  after_mesh.V = out_v[best];
  after_mesh.N = su::vertex_normals(after_mesh.V, after_mesh.F);
  const double extent = (b.row(1) - b.row(0)).maxCoeff();
  const double line_r = 0.0035 * extent;
  su::TriMesh before = with_colour(in[best], kOriginal);
  append(before, cage_lines(cage, fitted[best], line_r, {0.25f, 0.25f, 0.25f}));
  su::TriMesh after = with_colour(after_mesh, kResult);
  append(after, cage_lines(cage, out_c[best], line_r, {0.35f, 0.02f, 0.02f}));
  Box box;
  box.add(before.V);
  box.add(after.V);
  const int w = o.width * 2 / 3, h = o.height * 4 / 3;
  tr::ToonRenderer r(w, h);
  const tr::ToonParams params = figure_params();
  const ta::Camera cam = framing_camera(box, Eigen::Vector3d(0.45, 0.15, 1).normalized(), w, h);
  cv::Mat p1 = r.render_toon(before, cam, params);
  cv::Mat p2 = r.render_toon(after, cam, params);
  cv::Mat p3 =
      superpose(r, with_colour(in[best], kOriginal), with_colour(after_mesh, kResult), cam, params);
  tr::draw_label(p1, "captured + fitted cage", {6, 6});
  tr::draw_label(p2, "cage-filtered + filtered cage", {6, 6});
  tr::draw_label(p3, "superposed (captured translucent)", {6, 6});
  const int la = filter.lookahead_frames();
  const double la_ms = 1000.0 * la / rate;
  std::vector<std::string> lines = {
      dir.filename().string() + ": frame " + std::to_string(best) + " of " + std::to_string(count) +
          " (" + fmt("%.4g", rate) + " Hz), " + std::to_string(bind.vertex_count()) +
          " vertices; " +
          (o.cage.empty() ? std::string("a box cage")
                          : "cage " + fs::path(o.cage).filename().string()) +
          ": " + std::to_string(cage.vertex_count()) +
          " handles, harmonic coordinates (res 40, 16 kept)",
      "sigma " + fmt("%.3f", o.sigma) + " s   A " + fmt("%.2f", o.amplitude) + "   lookahead " +
          std::to_string(la) + " frames (" + fmt("%.1f", la_ms) +
          " ms)   variant detail (v + W(c~ - c))   bone ratio: none (a surface, no bones)",
      "surface moved by the filter: mean " + fmt("%.4f", best_mean) + "  max " +
          fmt("%.4f", best_max) + " (units; extent " + fmt("%.3f", extent) +
          ")   fit residual max " + fmt("%.2g", residual_max)};
  const std::string file = "cage_filter.png";
  write_png(tr::with_caption(hconcat({p1, p2, p3}), lines), g.dir / file);
  g.add(file, "Fig. 8 style: cage and surface before and after the cage filter", lines,
        {{"kind", "cage"},
         {"sequence", dir.filename().string()},
         {"frame", best},
         {"frames", count},
         {"rate_hz", rate},
         {"handles", cage.vertex_count()},
         {"cage", o.cage.empty() ? "box" : fs::path(o.cage).filename().string()},
         {"regularisation", o.regularisation},
         {"sigma_s", o.sigma},
         {"amplitude", o.amplitude},
         {"lookahead_frames", la},
         {"lookahead_ms", la_ms},
         {"displacement_mean", best_mean},
         {"displacement_max", best_max},
         {"fit_residual_max", residual_max}});
  if (posed) *posed = after_mesh;
  if (pose_note)
    *pose_note = "pose: frame " + std::to_string(best) + " of " + dir.filename().string() +
                 " after the cage filter (sigma " + fmt("%.3f", o.sigma) + " s, A " +
                 fmt("%.2f", o.amplitude) + ", lookahead " + std::to_string(la) + " frames, " +
                 fmt("%.1f", la_ms) + " ms)";
  return static_cast<int>(best);
}

// Fig. 12: the toon look, tau = (1 - beta) toon[n.l] + beta sigma, over beta and outlines.
void toon_figure(const Options& o, Gallery& g, const su::TriMesh* posed,
                 const std::string& pose_note) {
  toonstage::sim::Performer perf = toonstage::sim::make_performer();
  su::TriMesh mesh = perf.mesh;
  const bool use_pose = posed && posed->V.rows() == mesh.V.rows() && posed->F == mesh.F;
  if (use_pose) {
    mesh.V = posed->V;
    mesh.N = su::vertex_normals(mesh.V, mesh.F);
  }
  // sigma: the albedo with per-vertex noise (a camera's), through diffusion-contraction at the
  // daemon's defaults, as the colour path hands it to the renderer.
  std::mt19937 rng(12);
  std::normal_distribution<float> noise(0.0f, 0.06f);
  Eigen::MatrixXf rho = mesh.C;
  for (Eigen::Index i = 0; i < rho.size(); ++i)
    rho.data()[i] = std::clamp(rho.data()[i] + noise(rng), 0.0f, 1.0f);
  ta::DiffusionContractionParams dp;
  dp.mu = 0.3;
  dp.iterations = 4;
  mesh.C = ta::DiffusionContraction(mesh.F, mesh.vertex_count()).apply(rho, dp);
  const int w = o.width / 2, h = o.height * 5 / 6;
  Box box;
  box.add(mesh.V);
  const ta::Camera cam = framing_camera(box, Eigen::Vector3d(0.35, 0.2, 1).normalized(), w, h, 30);
  tr::ToonRenderer r(w, h);
  std::vector<cv::Mat> rows;
  const double betas[] = {0.0, 0.35, 0.7};
  for (const double outline : {3.0, 0.0}) {
    std::vector<cv::Mat> row;
    for (const double beta : betas) {
      tr::ToonParams p;
      p.beta = beta;
      p.outline_width_px = outline;
      cv::Mat img = r.render_toon(mesh, cam, p);
      tr::draw_label(
          img, "beta " + fmt("%.2f", beta) + (outline > 0 ? ", outline 3 px" : ", no outline"),
          {4, 4}, 0.42);
      row.push_back(img);
    }
    rows.push_back(hconcat(row));
  }
  cv::Mat img;
  cv::vconcat(rows, img);
  std::vector<std::string> lines = {
      "tau = (1 - beta) toon[n.l] + beta sigma; toon map " + tr::default_toon_map().name +
          ", beta 0 / 0.35 / 0.7, outlines 3 px (top) and none (bottom)",
      "sigma: the performer's albedo + per-vertex noise (0.06), diffusion-contraction mu 0.3, 4 "
      "iterations; " +
          (use_pose ? pose_note : std::string("pose: the performer's rest pose"))};
  const std::string file = "toon_look.png";
  write_png(tr::with_caption(img, lines), g.dir / file);
  g.add(file, "Fig. 12 style: the toon look at beta 0, 0.35, 0.7, with and without outlines", lines,
        {{"kind", "toon"},
         {"betas", {0.0, 0.35, 0.7}},
         {"outline_px", {3.0, 0.0}},
         {"mu", dp.mu},
         {"iterations", dp.iterations},
         {"vertices", mesh.vertex_count()}});
}

int run(const Options& o) {
  std::set<std::string> want;
  {
    std::stringstream ss(o.figures);
    for (std::string f; std::getline(ss, f, ',');) {
      if (f != "stretch" && f != "filter" && f != "cage" && f != "toon")
        throw toonstage::Error("--figures: unknown figure '" + f +
                               "' (stretch, filter, cage, toon)");
      want.insert(f);
    }
  }
  if (want.count("cage") && o.surface.empty() && o.figures != Options{}.figures)
    throw toonstage::Error(
        "--figures cage needs --surface SEQ (e.g. `toonstage skin performer CLIP -o SEQ`)");
  Gallery g;
  g.dir = o.output;
  fs::create_directories(g.dir);
  json clips = json::array();
  if (o.append && fs::exists(g.dir / "gallery.json")) {
    std::ifstream in(g.dir / "gallery.json");
    const json old = json::parse(in, nullptr, false);
    if (old.is_discarded() || !old.contains("figures"))
      throw toonstage::Error((g.dir / "gallery.json").string() + ": not a gallery to append to");
    g.figures = old["figures"];
    if (old.contains("clips")) clips = old["clips"];
  }
  for (const auto& c : o.clips)
    if (std::find(clips.begin(), clips.end(), c) == clips.end()) clips.push_back(c);
  for (std::size_t i = 0; i < o.clips.size(); ++i) {
    const bool first = i == 0;
    if (!want.count("stretch") && !(first && want.count("filter"))) break;
    const Stylized s = stylize(o, o.clips[i], tf::FilterMode::kReview);
    if (want.count("stretch")) stretch_figure(o, s, g);
    if (first && want.count("filter")) filter_figure(o, o.clips[i], s, g);
    std::printf("%s: bone ratio %.3f..%.3f, lookahead %d frames\n", s.name.c_str(),
                s.result.stats.bone_ratio_min, s.result.stats.bone_ratio_max,
                s.result.stats.lookahead_frames);
  }
  su::TriMesh posed;
  std::string pose_note;
  bool have_pose = false;
  if (want.count("cage") && !o.surface.empty()) {
    cage_figure(o, g, &posed, &pose_note);
    have_pose = true;
  }
  if (want.count("cage") && o.surface.empty())
    std::printf("no cage figure: it needs --surface SEQ (toonstage skin performer CLIP -o SEQ)\n");
  if (want.count("toon")) toon_figure(o, g, have_pose ? &posed : nullptr, pose_note);

  json doc;
  doc["generator"] = "toonstage gallery";
  doc["clips"] = clips;
  doc["figures"] = g.figures;
  std::ofstream(g.dir / "gallery.json") << doc.dump(2) << "\n";
  std::ofstream md(g.dir / "index.md");
  md << "# Gallery\n\nThe paper's figures on the repository's sample clips, made by `toonstage "
        "gallery` (`scripts/gallery.sh` regenerates this folder from tests/data). Each picture's "
        "numbers are drawn under it, and are also in gallery.json.\n\n";
  for (const auto& f : g.figures) {
    md << "## " << f["title"].get<std::string>() << "\n\n![" << f["title"].get<std::string>()
       << "](" << f["file"].get<std::string>() << ")\n\n";
    for (const auto& l : f["caption"]) md << "- " << l.get<std::string>() << "\n";
    md << "\n";
  }
  std::printf("wrote %zu figures to %s\n", g.figures.size(), g.dir.string().c_str());
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "gallery", "Render the paper's figures (Fig. 2/3, filter, Fig. 8, Fig. 12) from clips to PNGs",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option(
             "CLIP", o->clips,
             "BVH or C3D clips: a Fig. 2/3 picture each; the first also gets the filter plot")
          ->required()
          ->check(CLI::ExistingFile);
      sub.add_option("-o,--output", o->output, "output folder (PNGs, gallery.json, index.md)")
          ->required();
      sub.add_option(
             "--surface", o->surface,
             "mesh sequence for the cage figure (from `toonstage skin performer CLIP -o SEQ`)")
          ->check(CLI::ExistingDirectory);
      sub.add_option(
             "--cage", o->cage,
             "cage of the cage figure (e.g. `toonstage skin ... --write-cage`); default: a box")
          ->check(CLI::ExistingFile);
      sub.add_option(
             "--bind", o->bind,
             "bind mesh of the cage (e.g. `toonstage skin ... --write-rest`); default: frame 0")
          ->check(CLI::ExistingFile);
      sub.add_option("--regularisation", o->regularisation, "cage fit's pull to the previous frame")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 1.0));
      sub.add_flag("--append", o->append,
                   "add to the folder's gallery.json and index.md instead of starting them anew");
      sub.add_option("--figures", o->figures, "comma-separated: stretch, filter, cage, toon")
          ->capture_default_str();
      sub.add_option("--marker-set", o->marker_set, "YAML marker set for C3D clips")
          ->check(CLI::ExistingFile);
      sub.add_option("--joint", o->joint, "joint of the filter plot (default Hips; else the root)")
          ->capture_default_str();
      sub.add_option("--sigma", o->sigma, "LoG sigma, seconds")
          ->capture_default_str()
          ->check(CLI::Range(1e-3, 2.0));
      sub.add_option("--amplitude", o->amplitude, "cartoon filter amplitude A")
          ->capture_default_str()
          ->check(CLI::Range(-10.0, 10.0));
      sub.add_option("--elongation-gain", o->elongation_gain,
                     "elongation along the bone from the joint's speed, seconds (0 = off)")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 10.0));
      sub.add_option("--instants", o->instants, "poses superposed per Fig. 2/3 picture")
          ->capture_default_str()
          ->check(CLI::Range(1, 12));
      sub.add_option("--frames", o->frames, "use only the first N frames of each clip (0 = all)")
          ->capture_default_str()
          ->check(CLI::Range(0, 1 << 30));
      sub.add_option("--width", o->width, "panel width")
          ->capture_default_str()
          ->check(CLI::Range(160, 1920));
      sub.add_option("--height", o->height, "panel height")
          ->capture_default_str()
          ->check(CLI::Range(120, 1080));
      return [o] { return run(*o); };
    });

}  // namespace
