// toonstage stretch: the skeletal squash-and-stretch of the paper's §3 over a whole clip.
//   BVH in: rotations + root translation cartoon-filtered, end-effector/elongation/edit
//           constraints, Laplacian solve; out: a BVH with position channels on every joint.
//   C3D in: markers solved frame by frame to a rotation skeleton with a marker set (default: the
//           built-in CMU set) that has a hierarchy, then the same stylizer; out: the same kind of
//           BVH, in the C3D's units.
// One implementation: the stylizer (core/stretch/skeletal_stylizer.hpp) that toonstaged runs on
// its live pose path, with the same defaults (StretchParams{}). Prints the per-clip statistics
// and the per-frame cost.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "core/common/error.hpp"
#include "core/filter/cartoon_filter.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "core/motion/marker_set.hpp"
#include "core/stretch/stretch_clip.hpp"
#include "firmware-host/cli/command.hpp"

namespace fs = std::filesystem;
namespace mo = toonstage::motion;
namespace ts = toonstage::stretch;
namespace tf = toonstage::filter;

namespace {

// The defaults are the stylizer's own (the daemon's too).
const ts::StretchParams kDefaults{};

struct Options {
  std::string input;
  std::string output;
  double sigma = kDefaults.filter.sigma_s;
  double amplitude = kDefaults.filter.amplitude;
  double support = kDefaults.filter.support_sigmas;
  std::string mode = tf::to_string(kDefaults.filter.mode);
  std::string edits;
  std::string marker_set;
  int smooth = kDefaults.smooth_iterations;
  bool no_effectors = false;
  double effector_weight = kDefaults.effectors.weight;
  double elongation_gain = kDefaults.elongation.enabled ? kDefaults.elongation.gain : 0.0;
  double elongation_clamp = kDefaults.elongation.clamp;
  bool free_root = false;
  int decimals = 6;
};

std::string lower_ext(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

void print_stats(const ts::StretchStats& s) {
  std::printf("frames            %d\n", s.frames);
  std::printf("bone length ratio min %.4f  median %.4f  max %.4f\n", s.bone_ratio_min,
              s.bone_ratio_median, s.bone_ratio_max);
  std::printf("effector residual rms %.6g  max %.6g\n", s.residual_rms, s.residual_max);
  std::printf("root drift max    %.6g\n", s.root_drift_max);
  std::printf("factorisations    %lld (failed solves %lld)\n",
              static_cast<long long>(s.factorisations), static_cast<long long>(s.failed_solves));
  std::printf("stylizer per frame median %.2f us  p99 %.2f us\n", s.frame_us_median,
              s.frame_us_p99);
  std::printf("lookahead         %d frames\n", s.lookahead_frames);
}

int run(const Options& o) {
  ts::StretchParams p;
  p.filter.sigma_s = o.sigma;
  p.filter.amplitude = o.amplitude;
  p.filter.support_sigmas = o.support;
  p.filter.mode = o.mode == "live" ? tf::FilterMode::kLive : tf::FilterMode::kReview;
  p.effectors.enabled = !o.no_effectors;
  p.effectors.weight = o.effector_weight;
  p.elongation.enabled = o.elongation_gain > 0.0;  // 0 = off
  p.elongation.gain = o.elongation_gain;
  p.elongation.clamp = o.elongation_clamp;
  p.smooth_iterations = o.smooth;
  p.fix_root = !o.free_root;
  if (!o.edits.empty()) p.edits = ts::load_edits(o.edits);

  const std::string ext = lower_ext(o.input);
  mo::BvhWriteOptions wo;
  wo.decimals = o.decimals;
  if (ext == ".bvh") {
    const mo::MotionClip clip = mo::read_bvh(o.input);
    tf::validate(p.filter, clip.rate());
    mo::MotionClip filtered;
    const ts::StretchResult r = ts::stretch_clip(clip, p, &filtered);
    mo::write_bvh(o.output, ts::stretched_bvh(filtered, r), wo);
    print_stats(r.stats);
  } else if (ext == ".c3d") {
    const mo::C3dFile c = mo::read_c3d(o.input);
    for (const auto& w : c.warnings) std::fprintf(stderr, "toonstage stretch: %s\n", w.c_str());
    const mo::MarkerSet set =
        o.marker_set.empty() ? mo::cmu31_marker_set() : mo::load_marker_set(o.marker_set);
    const ts::MarkerStretch m = ts::stretch_markers(c, set, p);
    mo::write_bvh(o.output, ts::stretched_bvh(m.filtered, m.result), wo);
    std::printf("markers matched   %d of %d (set '%s'), units %s\n", m.matched_labels,
                c.point_count(), set.name.c_str(), c.units.c_str());
    if (m.held_joint_frames) {
      std::printf("joint-frames held %d (no marker of the joint)\n", m.held_joint_frames);
    }
    print_stats(m.result.stats);
  } else {
    throw toonstage::Error(o.input + ": expected a .bvh or .c3d file");
  }
  std::printf("wrote             %s\n", o.output.c_str());
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "stretch", "Cartoon squash-and-stretch of a BVH or C3D clip (paper §3) to a BVH",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("IN", o->input, "Input .bvh or .c3d")->required()->check(CLI::ExistingFile);
      sub.add_option("-o,--output", o->output, "Output .bvh")->required();
      sub.add_option("--sigma", o->sigma, "LoG sigma, seconds")
          ->capture_default_str()
          ->check(CLI::Range(1e-4, 10.0));
      sub.add_option("--amplitude", o->amplitude, "Cartoon filter amplitude A")
          ->capture_default_str()
          ->check(CLI::Range(-20.0, 20.0));
      sub.add_option("--support", o->support, "Kernel support, in sigmas")
          ->capture_default_str()
          ->check(CLI::Range(1.0, 8.0));
      sub.add_option("--mode", o->mode, "Filter mode")
          ->capture_default_str()
          ->check(CLI::IsMember({"review", "live"}));
      sub.add_option("--edits", o->edits, "YAML edits file (joint targets)")
          ->check(CLI::ExistingFile);
      sub.add_option("--marker-set", o->marker_set, "YAML marker set for C3D input")
          ->check(CLI::ExistingFile);
      sub.add_option("--smooth", o->smooth, "Temporal smoothing iterations after the solve")
          ->capture_default_str()
          ->check(CLI::Range(0, 1000));
      sub.add_flag("--no-effectors", o->no_effectors,
                   "Do not constrain end effectors to their filtered trajectories");
      sub.add_option("--effector-weight", o->effector_weight, "Weight of end-effector targets")
          ->capture_default_str()
          ->check(CLI::Range(1e-6, 1e6));
      sub.add_option("--elongation-gain", o->elongation_gain,
                     "Elongation along the bone driven by the joint's speed: gain, seconds (0 = "
                     "off)")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 10.0));
      sub.add_option("--elongation-clamp", o->elongation_clamp, "Maximum relative elongation")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 10.0));
      sub.add_flag("--free-root", o->free_root, "Let the root move (default: fixed)");
      sub.add_option("--decimals", o->decimals, "Decimals in the output BVH (-1: exact)")
          ->capture_default_str()
          ->check(CLI::Range(-1, 17));
      return [o] { return run(*o); };
    });

}  // namespace
