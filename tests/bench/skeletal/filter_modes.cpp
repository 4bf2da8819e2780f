// Live vs review cartoon filter on the real clips of tests/data: per clip, the RMS joint (or
// marker) position difference between live and review output, relative to the review mode's own
// exaggeration (RMS of review − original), and the delay each mode adds. Prints a Markdown table
// (docs/performance.md, "Filter modes"), one column per live predictor.
//
// --select also prints the parameter grid of the kOptimalFir motion model evaluated on the
// training clips only (kTraining below: one BVH and two C3D takes, three sources, 50–120 Hz) and
// the point with the lowest mean ratio there; the library's defaults are that point. The table
// reports every clip, the held-out ones marked.
// --bounds also prints, per C3D clip, the best fixed causal+2 FIR fitted on the clip itself (an
// in-sample bound for any fixed linear live filter), and the BVH clips' FK joint positions
// filtered as position trajectories.
// Run: build-*/tests/bench/skeletal/toonstage_filter_modes [DATA_DIR] [--select] [--bounds]
//      (default tests/data)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "core/filter/cartoon_filter.hpp"
#include "core/filter/motion_filter.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"

using namespace toonstage;
namespace fs = std::filesystem;

namespace {

// Parameter selection uses these clips only (chosen before any kOptimalFir figure was seen).
// The six Eb015* files are one take processed six ways (identical figures): all count as
// training, and once.
const char* const kTraining[] = {"cmu_02_04_jump.bvh", "Vicon.c3d", "Eb015pi.c3d"};

bool is_training(const std::string& file) {
  if (file.rfind("Eb015", 0) == 0) return true;
  for (const char* t : kTraining) {
    if (file == t) return true;
  }
  return false;
}

using Frames = std::vector<Eigen::MatrixX3d>;

double rms(const Frames& a, const Frames& b, int skip) {
  double s = 0.0;
  std::size_t n = 0;
  for (std::size_t t = static_cast<std::size_t>(skip);
       t + static_cast<std::size_t>(skip) < a.size(); ++t) {
    s += (a[t] - b[t]).rowwise().squaredNorm().sum();
    n += static_cast<std::size_t>(a[t].rows());
  }
  return n ? std::sqrt(s / static_cast<double>(n)) : 0.0;
}

Frames fk(const motion::MotionClip& c) {
  Frames out;
  for (int t = 0; t < c.frame_count(); ++t)
    out.push_back(motion::joint_positions(c.skeleton, c.frame(t)));
  return out;
}

Frames split(const Eigen::MatrixXd& m) {
  Frames out;
  const int markers = static_cast<int>(m.cols() / 3);
  for (int t = 0; t < m.rows(); ++t) {
    Eigen::MatrixX3d p(markers, 3);
    for (int k = 0; k < markers; ++k) p.row(k) = m.block<1, 3>(t, 3 * k);
    out.push_back(p);
  }
  return out;
}

// One clip, loaded once, with its review output.
struct Clip {
  std::string file;
  std::string label;
  double rate = 0.0;
  bool bvh = false;
  motion::MotionClip motion;
  Eigen::MatrixXd traj;  // C3D: markers valid in every frame, frames × 3·markers
  Frames review;
  int skip = 0;
  double exaggeration = 0.0;  // RMS(review − original)

  Frames run(const filter::CartoonFilterParams& p) const {
    return bvh ? fk(filter::filter_motion(motion, p))
               : split(filter::cartoon_filter(traj, rate, p));
  }
  double ratio(const filter::CartoonFilterParams& live) const {
    return exaggeration > 0 ? rms(run(live), review, skip) / exaggeration : 0.0;
  }
};

bool load(const fs::path& f, const filter::CartoonFilterParams& review, Clip& c) {
  const std::string ext = f.extension().string();
  c.file = f.filename().string();
  Frames orig;
  if (ext == ".bvh") {
    c.bvh = true;
    c.motion = motion::read_bvh(f);
    c.rate = c.motion.rate();
    if (c.motion.frame_count() < 4 * filter::kernel_radius(review, c.rate)) return false;
    c.label = c.file;
    orig = fk(c.motion);
  } else if (ext == ".c3d") {
    const motion::C3dFile d = motion::read_c3d(f);
    // Markers valid in every frame (gaps are a solver question, not a filter one).
    std::vector<int> keep;
    for (int m = 0; m < d.point_count(); ++m) {
      if (d.valid.col(m).minCoeff() > 0) keep.push_back(m);
    }
    c.rate = d.rate;
    c.traj.resize(d.frame_count(), 3 * static_cast<int>(keep.size()));
    for (int t = 0; t < d.frame_count(); ++t) {
      for (std::size_t k = 0; k < keep.size(); ++k) {
        c.traj.block<1, 3>(t, 3 * static_cast<int>(k)) = d.point(t, keep[k]).transpose();
      }
    }
    c.label = c.file + " (" + std::to_string(keep.size()) + " markers)";
    orig = split(c.traj);
  } else {
    return false;
  }
  // Skip the review kernel's radius at both ends: the clip boundaries are not live behaviour.
  c.skip = filter::kernel_radius(review, c.rate);
  c.review = c.run(review);
  c.exaggeration = rms(c.review, orig, c.skip);
  if (!is_training(c.file)) c.label += " †";
  return true;
}

// The best fixed causal+2 FIR for one clip, fitted on that clip itself (so an optimistic,
// in-sample bound for any fixed linear live filter): the kOptimalFir KKT with the clip's own
// second-moment matrix of windows (centre sample removed) in place of the model's covariance,
// history H frames; returns RMS(live − review) / RMS(review − original) over all channels.
double fixed_fir_bound(const Eigen::MatrixXd& f, double rate, const filter::CartoonFilterParams& p,
                       int hist) {
  const int radius = filter::kernel_radius(p, rate);
  const std::vector<double> kern = filter::log_kernel(p, rate);
  const int lo = -std::max(hist, radius);
  const int n = radius - lo + 1;
  const auto frames = static_cast<int>(f.rows());
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd x(n);
  for (int c = 0; c < f.cols(); ++c) {
    for (int t = -lo; t + radius < frames; ++t) {
      for (int j = 0; j < n; ++j) x[j] = f(t + lo + j, c) - f(t, c);
      s.selfadjointView<Eigen::Lower>().rankUpdate(x);
    }
  }
  s = s.selfadjointView<Eigen::Lower>();
  Eigen::VectorXd k = Eigen::VectorXd::Zero(n);
  for (int o = -radius; o <= radius; ++o) k[o - lo] = kern[static_cast<std::size_t>(o + radius)];
  const int look = 2;
  const int nw = hist + look + 1;
  const int first = -hist - lo;
  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(nw + 2, nw + 2);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(nw + 2);
  kkt.topLeftCorner(nw, nw) = s.block(first, first, nw, nw);
  rhs.head(nw) = s.middleRows(first, nw) * k;
  for (int r = 0; r < nw; ++r) {
    kkt(nw, r) = kkt(r, nw) = 1.0;
    kkt(nw + 1, r) = kkt(r, nw + 1) = r - hist;
  }
  for (int j = 0; j < n; ++j) {
    rhs[nw] += k[j];
    rhs[nw + 1] += (j + lo) * k[j];
  }
  const Eigen::VectorXd w = kkt.fullPivLu().solve(rhs).head(nw);
  Eigen::VectorXd d = k;
  for (int r = 0; r < nw; ++r) d[first + r] -= w[r];
  return std::sqrt(d.dot(s * d) / k.dot(s * k));
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Variant {
  std::string name;
  std::function<void(filter::CartoonFilterParams&, double rate)> set;
};

}  // namespace

int main(int argc, char** argv) {
  fs::path data = "tests/data";
  bool select = false;
  bool bounds = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--select") == 0) {
      select = true;
    } else if (std::strcmp(argv[i], "--bounds") == 0) {
      bounds = true;
    } else {
      data = argv[i];
    }
  }
  if (!fs::exists(data)) {
    std::fprintf(stderr, "no data folder at %s\n", data.c_str());
    return 2;
  }
  filter::CartoonFilterParams review;
  review.sigma_s = 0.05;
  review.amplitude = 1.0;
  filter::CartoonFilterParams live_base = review;
  live_base.mode = filter::FilterMode::kLive;

  std::vector<fs::path> files;
  for (const char* sub : {"bvh", "c3d", "c3d-org"}) {
    if (!fs::exists(data / sub)) continue;
    for (const auto& e : fs::directory_iterator(data / sub)) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<Clip> clips;
  for (const auto& f : files) {
    Clip c;
    if (load(f, review, c)) clips.push_back(std::move(c));
  }

  auto polynomial = [](int degree, double fit_sigmas) {
    return [=](filter::CartoonFilterParams& p, double rate) {
      p.live_predictor = filter::LivePredictor::kPolynomial;
      p.live_fit_degree = degree;
      p.live_fit_frames = std::max(3, static_cast<int>(std::lround(fit_sigmas * p.sigma_s * rate)));
    };
  };

  if (bounds) {
    // (1) C3D: the in-sample bound for a fixed causal+2 FIR (history L, 2L, 4L).
    std::printf(
        "Fixed causal+2 FIR fitted on each C3D clip itself (in-sample bound)\n\n"
        "| clip | H = L | H = 2L | H = 4L |\n|---|---|---|---|\n");
    for (const Clip& c : clips) {
      if (c.bvh) continue;
      const int radius = filter::kernel_radius(review, c.rate);
      std::printf("| %s |", c.label.c_str());
      for (int m : {1, 2, 4})
        std::printf(" %.3f |", fixed_fir_bound(c.traj, c.rate, review, m * radius));
      std::printf("\n");
    }
    // (2) BVH: the FK joint positions filtered as position trajectories (as the C3D markers
    // are), each predictor at its defaults.
    std::printf(
        "\nBVH joint positions (after FK of the unfiltered clip) filtered as positions\n\n"
        "| clip | line | optimal FIR | adaptive FIR | selected FIR | in-sample bound, H = L |\n"
        "|---|---|---|---|---|---|\n");
    for (const Clip& c : clips) {
      if (!c.bvh) continue;
      Clip pc;
      pc.file = c.file;
      pc.label = c.label;
      pc.rate = c.rate;
      const Frames o = fk(c.motion);
      pc.traj.resize(static_cast<Eigen::Index>(o.size()), 3 * o[0].rows());
      for (std::size_t t = 0; t < o.size(); ++t) {
        for (int j = 0; j < o[0].rows(); ++j) {
          pc.traj.block<1, 3>(static_cast<Eigen::Index>(t), 3 * j) = o[t].row(j);
        }
      }
      pc.skip = c.skip;
      pc.review = pc.run(review);
      pc.exaggeration = rms(pc.review, split(pc.traj), pc.skip);
      std::printf("| %s |", pc.label.c_str());
      for (auto pr : {filter::LivePredictor::kPolynomial, filter::LivePredictor::kOptimalFir,
                      filter::LivePredictor::kAdaptiveFir, filter::LivePredictor::kSelectedFir}) {
        filter::CartoonFilterParams p = live_base;
        p.live_predictor = pr;
        std::printf(" %.3f |", pc.ratio(p));
      }
      std::printf(" %.3f |\n", fixed_fir_bound(pc.traj, pc.rate, review, c.skip));
    }
    std::printf("\n");
  }

  if (select) {
    std::printf("kOptimalFir grid on the training clips:");
    for (const char* t : kTraining) std::printf(" %s", t);
    std::printf("\n\n| order | timescale s | noise | history | mean ratio |");
    for (const char* t : kTraining) std::printf(" %s |", t);
    std::printf("\n|---|---|---|---|---|");
    for (std::size_t i = 0; i < std::size(kTraining); ++i) std::printf("---|");
    std::printf("\n");
    double best = 1e300;
    filter::CartoonFilterParams best_p = live_base;
    for (int order : {1, 2, 3}) {
      for (double scale : {0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0}) {
        for (double noise : {1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2}) {
          for (double hist_sigmas : {3.0, 6.0}) {
            filter::CartoonFilterParams p = live_base;
            p.live_predictor = filter::LivePredictor::kOptimalFir;
            p.live_model_order = order;
            p.live_model_timescale_s = scale;
            p.live_model_noise = noise;
            double sum = 0.0;
            std::vector<double> ratios;
            for (const Clip& c : clips) {
              if (!is_training(c.file) ||
                  (c.file.rfind("Eb015", 0) == 0 && c.file != "Eb015pi.c3d")) {
                continue;
              }
              p.live_history_frames =
                  static_cast<int>(std::ceil(hist_sigmas * p.sigma_s * c.rate - 1e-9));
              ratios.push_back(c.ratio(p));
              sum += ratios.back();
            }
            const double mean = sum / static_cast<double>(ratios.size());
            std::printf("| %d | %.2f | %.0e | %.0fσ | %.3f |", order, scale, noise, hist_sigmas,
                        mean);
            for (double r : ratios) std::printf(" %.3f |", r);
            std::printf("\n");
            if (mean < best) {
              best = mean;
              best_p = p;
              best_p.live_history_frames = static_cast<int>(hist_sigmas);  // in σ, for the print
            }
          }
        }
      }
    }
    std::printf(
        "\nkAdaptiveFir grid on the same clips\n\n| memory s | loading | warm-up s | "
        "mean ratio |");
    for (const char* t : kTraining) std::printf(" %s |", t);
    std::printf("\n|---|---|---|---|---|");
    for (std::size_t i = 0; i < std::size(kTraining); ++i) std::printf("---|");
    std::printf("\n");
    double best_a = 1e300;
    filter::CartoonFilterParams best_ap = live_base;
    for (double memory : {2.0, 4.0, 8.0, 16.0}) {
      for (double prior : {0.0, 0.25, 1.0, 4.0})
        for (double loading : {1e-3, 1e-2}) {
          for (double warmup : {0.25, 1.0}) {
            filter::CartoonFilterParams p = live_base;
            p.live_adapt_prior_s = prior;
            p.live_predictor = filter::LivePredictor::kAdaptiveFir;
            p.live_adapt_memory_s = memory;
            p.live_adapt_loading = loading;
            p.live_adapt_warmup_s = warmup;
            std::vector<double> ratios;
            double sum = 0.0;
            for (const Clip& c : clips) {
              if (!is_training(c.file) ||
                  (c.file.rfind("Eb015", 0) == 0 && c.file != "Eb015pi.c3d")) {
                continue;
              }
              ratios.push_back(c.ratio(p));
              sum += ratios.back();
            }
            const double mean = sum / static_cast<double>(ratios.size());
            std::printf("| %.2f | %.2f | %.0e | %.2f | %.3f |", memory, prior, loading, warmup,
                        mean);
            for (double r : ratios) std::printf(" %.3f |", r);
            std::printf("\n");
            if (mean < best_a) {
              best_a = mean;
              best_ap = p;
            }
          }
        }
    }
    std::printf(
        "\nbest adaptive on training: memory %.2f s, prior %.2f s, loading %.0e, warm-up %.2f s, "
        "mean %.3f\n",
        best_ap.live_adapt_memory_s, best_ap.live_adapt_prior_s, best_ap.live_adapt_loading,
        best_ap.live_adapt_warmup_s, best_a);
    std::printf("\nkSelectedFir memory on the same clips\n\n| memory s | mean ratio |");
    for (const char* t : kTraining) std::printf(" %s |", t);
    std::printf("\n|---|---|");
    for (std::size_t i = 0; i < std::size(kTraining); ++i) std::printf("---|");
    std::printf("\n");
    double best_s = 1e300;
    double best_sm = 0.0;
    for (double memory : {0.25, 0.5, 1.0, 2.0, 4.0, 8.0}) {
      filter::CartoonFilterParams p = live_base;
      p.live_predictor = filter::LivePredictor::kSelectedFir;
      p.live_select_memory_s = memory;
      std::vector<double> ratios;
      double sum = 0.0;
      for (const Clip& c : clips) {
        if (!is_training(c.file) || (c.file.rfind("Eb015", 0) == 0 && c.file != "Eb015pi.c3d")) {
          continue;
        }
        ratios.push_back(c.ratio(p));
        sum += ratios.back();
      }
      const double mean = sum / static_cast<double>(ratios.size());
      std::printf("| %.2f | %.3f |", memory, mean);
      for (double r : ratios) std::printf(" %.3f |", r);
      std::printf("\n");
      if (mean < best_s) {
        best_s = mean;
        best_sm = memory;
      }
    }
    std::printf("\nbest selected on training: memory %.2f s, mean %.3f\n", best_sm, best_s);
    std::printf(
        "\nbest on training: order %d, timescale %.2f s, noise %.0e, history %dσ, mean %.3f\n\n",
        best_p.live_model_order, best_p.live_model_timescale_s, best_p.live_model_noise,
        best_p.live_history_frames, best);
  }

  const std::vector<Variant> variants = {
      {"line, 1σ (before)", polynomial(1, 1.0)},
      {"parabola, 1σ", polynomial(2, 1.0)},
      {"optimal FIR (default)",
       [](filter::CartoonFilterParams& p, double) {
         p.live_predictor = filter::LivePredictor::kOptimalFir;
       }},
      {"adaptive FIR", [](filter::CartoonFilterParams& p,
                          double) { p.live_predictor = filter::LivePredictor::kAdaptiveFir; }},
      {"selected FIR", [](filter::CartoonFilterParams& p, double) {
         p.live_predictor = filter::LivePredictor::kSelectedFir;
       }}};
  std::printf(
      "sigma %.3f s, A %.2f, support ±%.0f sigma; live lookahead 2 frames; "
      "† = held out of the parameter selection\n\n",
      review.sigma_s, review.amplitude, review.support_sigmas);
  std::printf("| clip | rate Hz | review delay ms | live delay ms | exaggeration (RMS) |");
  for (const auto& v : variants) std::printf(" live error / exaggeration, %s |", v.name.c_str());
  std::printf("\n|---|---|---|---|---|");
  for (std::size_t i = 0; i < variants.size(); ++i) std::printf("---|");
  std::printf("\n");
  std::vector<std::vector<double>> all(variants.size()), held_out(variants.size());
  std::string last;
  for (const Clip& c : clips) {
    std::vector<double> ratios;
    for (const auto& v : variants) {
      filter::CartoonFilterParams live = live_base;
      v.set(live, c.rate);
      ratios.push_back(c.ratio(live));
    }
    const double review_ms = 1000.0 * filter::lookahead_frames(review, c.rate) / c.rate;
    const double live_ms = 1000.0 * filter::lookahead_frames(live_base, c.rate) / c.rate;
    std::printf("| %s | %.4g | %.1f | %.1f | %.4g |", c.label.c_str(), c.rate, review_ms, live_ms,
                c.exaggeration);
    for (double r : ratios) std::printf(" %.3f |", r);
    std::printf("\n");
    // The Eb015 takes give identical figures (one take, six processings): count them once.
    const bool duplicate = c.file.rfind("Eb015", 0) == 0 && last.rfind("Eb015", 0) == 0;
    last = c.file;
    if (duplicate) continue;
    for (std::size_t i = 0; i < variants.size(); ++i) {
      all[i].push_back(ratios[i]);
      if (!is_training(c.file)) held_out[i].push_back(ratios[i]);
    }
  }
  std::printf("| median over distinct clips (%zu) | | | | |", all[0].size());
  for (const auto& v : all) std::printf(" %.3f |", median(v));
  std::printf("\n| median over held-out clips (%zu) | | | | |", held_out[0].size());
  for (const auto& v : held_out) std::printf(" %.3f |", median(v));
  std::printf("\n");
  return 0;
}
