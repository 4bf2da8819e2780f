#include "core/filter/cartoon_filter.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace toonstage::filter {

const char* to_string(FilterMode mode) {
  return mode == FilterMode::kLive ? "live" : "review";
}

const char* to_string(LivePredictor predictor) {
  switch (predictor) {
    case LivePredictor::kOptimalFir: return "optimal_fir";
    case LivePredictor::kAdaptiveFir: return "adaptive_fir";
    case LivePredictor::kSelectedFir: return "selected_fir";
    default: return "polynomial";
  }
}

void validate(const CartoonFilterParams& p, double rate_hz) {
  auto bad = [](const std::string& what) {
    throw std::invalid_argument("cartoon filter: " + what);
  };
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0) bad("rate must be positive");
  if (!std::isfinite(p.sigma_s) || p.sigma_s <= 0.0) bad("sigma_s must be positive");
  if (!std::isfinite(p.amplitude)) bad("amplitude must be finite");
  if (!std::isfinite(p.support_sigmas) || p.support_sigmas < 1.0 || p.support_sigmas > 8.0) {
    bad("support_sigmas must be in [1, 8]");
  }
  // A window of more than ~1e5 frames is a unit mistake (σ in ms), not a request.
  if (p.sigma_s * p.support_sigmas * rate_hz > 1e5) bad("sigma_s·support_sigmas·rate too large");
  if (p.live_lookahead_frames < 0 || p.live_lookahead_frames > 2) {
    bad("live_lookahead_frames must be 0, 1 or 2");
  }
  if (p.live_fit_frames != 0 && (p.live_fit_frames < 2 || p.live_fit_frames > 1000)) {
    bad("live_fit_frames must be 0 (auto) or in [2, 1000]");
  }
  if (p.live_fit_degree < 1 || p.live_fit_degree > 2) bad("live_fit_degree must be 1 or 2");
  if (p.live_predictor != LivePredictor::kPolynomial &&
      p.live_predictor != LivePredictor::kOptimalFir &&
      p.live_predictor != LivePredictor::kAdaptiveFir &&
      p.live_predictor != LivePredictor::kSelectedFir) {
    bad("live_predictor unknown");
  }
  if (!std::isfinite(p.live_adapt_memory_s) || p.live_adapt_memory_s <= 0.0 ||
      p.live_adapt_memory_s * rate_hz > 1e7) {
    bad("live_adapt_memory_s must be positive (and not absurdly long)");
  }
  if (!std::isfinite(p.live_adapt_refresh_s) || p.live_adapt_refresh_s < 0.0 ||
      p.live_adapt_refresh_s > 1e4) {
    bad("live_adapt_refresh_s must be in [0, 1e4]");
  }
  if (!std::isfinite(p.live_select_memory_s) || p.live_select_memory_s <= 0.0 ||
      p.live_select_memory_s * rate_hz > 1e7) {
    bad("live_select_memory_s must be positive (and not absurdly long)");
  }
  if (!std::isfinite(p.live_adapt_prior_s) || p.live_adapt_prior_s < 0.0 ||
      p.live_adapt_prior_s * rate_hz > 1e7) {
    bad("live_adapt_prior_s must be non-negative (and not absurdly long)");
  }
  if (!std::isfinite(p.live_adapt_warmup_s) || p.live_adapt_warmup_s < 0.0 ||
      p.live_adapt_warmup_s * rate_hz > 1e7) {
    bad("live_adapt_warmup_s must be non-negative (and not absurdly long)");
  }
  if (!std::isfinite(p.live_adapt_loading) || p.live_adapt_loading < 1e-9 ||
      p.live_adapt_loading > 1e6) {
    bad("live_adapt_loading must be in [1e-9, 1e6]");
  }
  if (p.live_model_order < 1 || p.live_model_order > 3) bad("live_model_order must be 1, 2 or 3");
  if (!std::isfinite(p.live_model_timescale_s) || p.live_model_timescale_s <= 0.0 ||
      p.live_model_timescale_s > 100.0) {
    bad("live_model_timescale_s must be in (0, 100]");
  }
  if (!std::isfinite(p.live_model_noise) || p.live_model_noise < 0.0 || p.live_model_noise > 1e6) {
    bad("live_model_noise must be in [0, 1e6]");
  }
  if (p.live_history_frames != 0 && (p.live_history_frames < 2 || p.live_history_frames > 1000)) {
    bad("live_history_frames must be 0 (auto) or in [2, 1000]");
  }
}

int kernel_radius(const CartoonFilterParams& p, double rate_hz) {
  validate(p, rate_hz);
  // A thousandth of a frame of slack: BVH files round Frame Time (CMU's .0083333 is 120.0005 Hz),
  // and 3σ at that rate must still be the 18 frames it is at 120 Hz, not 19.
  return std::max(1, static_cast<int>(std::ceil(p.support_sigmas * p.sigma_s * rate_hz - 1e-3)));
}

int live_fit_frames(const CartoonFilterParams& p, double rate_hz) {
  validate(p, rate_hz);
  if (p.live_fit_frames > 0) return p.live_fit_frames;
  return std::clamp(static_cast<int>(std::lround(p.sigma_s * rate_hz)), 3, 1000);
}

int live_history_frames(const CartoonFilterParams& p, double rate_hz) {
  if (p.live_history_frames > 0) {
    validate(p, rate_hz);
    return p.live_history_frames;
  }
  return std::max(2, kernel_radius(p, rate_hz));
}

int lookahead_frames(const CartoonFilterParams& p, double rate_hz) {
  const int r = kernel_radius(p, rate_hz);
  return p.mode == FilterMode::kLive ? std::min(r, p.live_lookahead_frames) : r;
}

std::vector<double> log_kernel(const CartoonFilterParams& p, double rate_hz) {
  const int radius = kernel_radius(p, rate_hz);
  const double dt = 1.0 / rate_hz;
  const double s2 = p.sigma_s * p.sigma_s;
  std::vector<double> k(static_cast<std::size_t>(2 * radius + 1));
  std::vector<double> g(k.size());
  double sum_k = 0.0;
  double sum_g = 0.0;
  for (int n = -radius; n <= radius; ++n) {
    const double tau = n * dt;
    const double gauss =
        std::exp(-0.5 * tau * tau / s2) / (std::sqrt(2.0 * std::numbers::pi) * p.sigma_s);
    // σ²·G''(τ) = (τ²/σ² − 1)·G(τ); times dt for the discrete convolution integral.
    const double v = (tau * tau / s2 - 1.0) * gauss * dt;
    k[static_cast<std::size_t>(n + radius)] = v;
    g[static_cast<std::size_t>(n + radius)] = gauss;
    sum_k += v;
    sum_g += gauss;
  }
  // Truncation and sampling leave Σk slightly off zero; remove it with a Gaussian-shaped
  // correction (smooth, symmetric) so constants and ramps are reproduced exactly.
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = p.amplitude * (k[i] - sum_k * g[i] / sum_g);
  return k;
}

namespace {

// Live mode in steady state (full history, t + lookahead just arrived) is a fixed causal FIR:
// the predicted samples are linear in the last live_fit_frames samples, so their kernel taps
// fold onto those. Offsets o = omin..lookahead relative to the output frame.
struct FoldedKernel {
  int omin = 0;
  std::vector<double> w;
};

FoldedKernel fold_live_kernel(const std::vector<double>& kernel, int radius, int look, int fit,
                              int degree) {
  FoldedKernel f;
  f.omin = std::min(-radius, look - fit + 1);
  f.w.assign(static_cast<std::size_t>(look - f.omin + 1), 0.0);
  auto at = [&](int o) -> double& { return f.w[static_cast<std::size_t>(o - f.omin)]; };
  for (int o = -radius; o <= look; ++o) at(o) += kernel[static_cast<std::size_t>(o + radius)];
  const int terms = std::min(degree + 1, fit);
  Eigen::MatrixXd v(fit, terms);
  for (int r = 0; r < fit; ++r) {
    const double x = static_cast<double>(r - fit + 1);
    double xp = 1.0;
    for (int d = 0; d < terms; ++d) {
      v(r, d) = xp;
      xp *= x;
    }
  }
  const Eigen::MatrixXd pinv = (v.transpose() * v).ldlt().solve(v.transpose());
  for (int o = look + 1; o <= radius; ++o) {
    const double k = kernel[static_cast<std::size_t>(o + radius)];
    const double x = static_cast<double>(o - look);
    for (int r = 0; r < fit; ++r) {
      double pr = 0.0;
      double xp = 1.0;
      for (int d = 0; d < terms; ++d) {
        pr += pinv(d, r) * xp;
        xp *= x;
      }
      at(look - fit + 1 + r) += k * pr;
    }
  }
  return f;
}

// Covariance of the kOptimalFir motion model at lag tau (seconds), unit variance.
double model_covariance(int order, double timescale_s, double tau) {
  const double r = std::abs(tau) / timescale_s;
  switch (order) {
    case 1: {
      const double a = std::sqrt(3.0) * r;
      return (1.0 + a) * std::exp(-a);
    }
    case 2: {
      const double a = std::sqrt(5.0) * r;
      return (1.0 + a + a * a / 3.0) * std::exp(-a);
    }
    default: return std::exp(-0.5 * r * r);
  }
}

// The FIR w on offsets −hist..avail minimising the expected squared difference to the centred
// kernel's output, E[(Σ_o (k[o] − w[o])·f(t+o))²], for f = model process + white noise, subject
// to Σ(k − w) = 0 and Σ o·(k − w) = 0 (constants and ramps reproduced exactly, as in review
// mode). A quadratic program with two equality constraints: one KKT solve.
FoldedKernel optimal_fir(const std::vector<double>& kernel, int radius, int avail, int hist,
                         double rate_hz, const CartoonFilterParams& p) {
  const int lo = std::min(-hist, -radius);
  const int n = radius - lo + 1;
  Eigen::MatrixXd cov(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      cov(i, j) = model_covariance(p.live_model_order, p.live_model_timescale_s,
                                   static_cast<double>(i - j) / rate_hz);
    }
    cov(i, i) += p.live_model_noise + 1e-12;
  }
  Eigen::VectorXd k = Eigen::VectorXd::Zero(n);
  for (int o = -radius; o <= radius; ++o) k[o - lo] = kernel[static_cast<std::size_t>(o + radius)];
  const int nw = hist + avail + 1;
  const int first = -hist - lo;
  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(nw + 2, nw + 2);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(nw + 2);
  kkt.topLeftCorner(nw, nw) = cov.block(first, first, nw, nw);
  rhs.head(nw) = cov.middleRows(first, nw) * k;
  for (int r = 0; r < nw; ++r) {
    const double o = static_cast<double>(r - hist);
    kkt(nw, r) = kkt(r, nw) = 1.0;
    kkt(nw + 1, r) = kkt(r, nw + 1) = o;
  }
  for (int i = 0; i < n; ++i) {
    rhs[nw] += k[i];
    rhs[nw + 1] += static_cast<double>(i + lo) * k[i];
  }
  const Eigen::VectorXd x = kkt.fullPivLu().solve(rhs);
  FoldedKernel f;
  f.omin = -hist;
  f.w.assign(x.data(), x.data() + nw);
  return f;
}

// kAdaptiveFir: solves channel FIRs from a velocity autocovariance g[0..lags−1] (lag in frames).
// With Σd = 0 the error only sees increments: E[(Σ d·f)²] = −Σ d_i d_j γ(|i−j|), γ the
// variogram, γ(h) = Σ_{u,v=1..h} g(u−v)/2 (a PSD g gives a valid γ). Same KKT as optimal_fir,
// with no allocation once the buffers are sized.
class AdaptiveSolver {
 public:
  void configure(const std::vector<double>& kernel, int radius, int look, int hist) {
    radius_ = radius;
    hist_ = hist;
    lo_ = std::min(-hist, -radius);
    n_ = radius - lo_ + 1;
    nw_ = hist + look + 1;
    k_.assign(static_cast<std::size_t>(n_), 0.0);
    for (int o = -radius; o <= radius; ++o) {
      k_[static_cast<std::size_t>(o - lo_)] = kernel[static_cast<std::size_t>(o + radius)];
    }
    ksum_ = 0.0;
    kmom_ = 0.0;
    for (int i = 0; i < n_; ++i) {
      ksum_ += k_[static_cast<std::size_t>(i)];
      kmom_ += static_cast<double>(i + lo_) * k_[static_cast<std::size_t>(i)];
    }
    gamma_.assign(static_cast<std::size_t>(n_), 0.0);
    kkt_.setZero(nw_ + 2, nw_ + 2);
    rhs_.setZero(nw_ + 2);
    lu_ = Eigen::PartialPivLU<Eigen::MatrixXd>(nw_ + 2);
  }
  int lags() const { return n_ - 1; }
  int taps() const { return nw_; }

  // g: lags() values with stride `stride`. Writes taps() values to w (stride `wstride`); returns
  // false (w untouched) when the estimate is degenerate.
  bool solve(const double* g, std::size_t stride, double loading, double* w, std::size_t wstride) {
    const double g0 = g[0] * (1.0 + loading);
    if (!(g0 > 1e-280) || !std::isfinite(g0)) return false;
    // Variogram, normalised by g0.
    gamma_[0] = 0.0;
    double partial = 0.0;  // Σ_{u=1}^{h−1} g(u)
    for (int h = 1; h < n_; ++h) {
      if (h >= 2) partial += g[static_cast<std::size_t>(h - 1) * stride] / g0;
      gamma_[static_cast<std::size_t>(h)] = gamma_[static_cast<std::size_t>(h - 1)] + 0.5 + partial;
    }
    const int first = -hist_ - lo_;
    for (int r = 0; r < nw_; ++r) {
      for (int q = 0; q < nw_; ++q) {
        kkt_(r, q) = -gamma_[static_cast<std::size_t>(std::abs(r - q))];
      }
      double acc = 0.0;
      for (int i = 0; i < n_; ++i) {
        acc -= gamma_[static_cast<std::size_t>(std::abs(first + r - i))] *
               k_[static_cast<std::size_t>(i)];
      }
      rhs_[r] = acc;
      const double o = static_cast<double>(r - hist_);
      kkt_(nw_, r) = kkt_(r, nw_) = 1.0;
      kkt_(nw_ + 1, r) = kkt_(r, nw_ + 1) = o;
    }
    kkt_(nw_, nw_) = kkt_(nw_ + 1, nw_ + 1) = kkt_(nw_, nw_ + 1) = kkt_(nw_ + 1, nw_) = 0.0;
    rhs_[nw_] = ksum_;
    rhs_[nw_ + 1] = kmom_;
    lu_.compute(kkt_);
    x_ = lu_.solve(rhs_);
    for (int r = 0; r < nw_; ++r) {
      if (!std::isfinite(x_[r])) return false;
    }
    for (int r = 0; r < nw_; ++r) w[static_cast<std::size_t>(r) * wstride] = x_[r];
    return true;
  }

 private:
  int radius_ = 0;
  int hist_ = 0;
  int lo_ = 0;
  int n_ = 0;
  int nw_ = 0;
  std::vector<double> k_;
  double ksum_ = 0.0;
  double kmom_ = 0.0;
  std::vector<double> gamma_;
  Eigen::MatrixXd kkt_;
  Eigen::VectorXd rhs_;
  Eigen::VectorXd x_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
};

// Scratch kept across frames (no allocation per frame once sized).
struct Work {
  std::vector<double> scratch;
  std::vector<const double*> rows;
  FoldedKernel folded;
  std::vector<FoldedKernel> fir;  // kOptimalFir, one per available lookahead 0..look
  bool live_fold = false;
  // kAdaptiveFir state: per-lag, per-channel velocity autocovariance (lag-major), per-tap,
  // per-channel FIR (tap-major), the newest frame folded into the estimate.
  AdaptiveSolver solver;
  // acov[h] = Σ_τ λ^(e−τ)·Δ(τ)·Δ(τ−h); read as λ^(h/2)·acov[h] (taper), which is the
  // autocorrelation of the sequence λ^((e−τ)/2)·Δ(τ) and so positive semi-definite.
  std::vector<double> acov;
  std::vector<double> taper;
  std::vector<double> taps;
  std::vector<double> dring;      // winsorised velocities, lags+1 frames × channels
  std::vector<double> msq;        // per channel Σ λ^(m−τ)·Δ(τ)², for the winsorising scale
  std::vector<double> med;        // scratch for the start-up median
  std::vector<double> mix;        // scratch: the autocorrelation a solve uses
  std::vector<double> prior_acf;  // the model's velocity autocorrelation
  double prior_frames = 0.0;      // its weight, in frames
  double weight = 0.0;            // Σ λ^(m−τ) over the folded frames
  std::int64_t first_folded = 1;
  std::int64_t solved = 0;  // channel solves so far
  double refresh = 1.0;     // frames between two solves of one channel
  std::int64_t updated_to = 0;
  // kSelectedFir state: the bank (tap-major per expert), per expert × channel tracking error,
  // per channel chosen expert.
  std::vector<std::vector<double>> bank;
  std::vector<double> score;
  std::vector<int> chosen;
  std::int64_t scored_to = 0;
  double select_forget = 1.0;
  std::int64_t folded_frames = 0;  // frames folded into the estimate
  double forget = 1.0;
  int per_frame = 1;        // channels re-solved per new frame
  std::int64_t warmup = 0;  // frames of history before the first re-solve
};

// The one per-frame routine both forms run. `row(i)` returns the raw input frame i for
// lo <= i <= known_end. Writes the filtered frame t.
template <class RowFn>
class FrameFilter {
 public:
  FrameFilter(int channels, int radius, int look, const CartoonFilterParams& p, double rate_hz,
              const std::vector<double>& kernel, Work& work)
      : c_(channels),
        radius_(radius),
        look_(look),
        mode_(p.mode),
        fir_mode_(p.mode == FilterMode::kLive && p.live_predictor != LivePredictor::kPolynomial),
        adaptive_(p.mode == FilterMode::kLive && p.live_predictor == LivePredictor::kAdaptiveFir),
        selected_(p.mode == FilterMode::kLive && p.live_predictor == LivePredictor::kSelectedFir),
        loading_(p.live_adapt_loading),
        fit_(p.live_fit_frames),
        degree_(p.live_fit_degree),
        kernel_(kernel),
        work_(work),
        scratch_(work.scratch),
        rows_(work.rows) {
    if (mode_ == FilterMode::kLive && !work_.live_fold) {
      work_.folded = fold_live_kernel(kernel_, radius_, look_, fit_, degree_);
      work_.fir.clear();
      if (fir_mode_) {
        const int hist = live_history_frames(p, rate_hz);
        for (int a = 0; a <= look_; ++a) {
          work_.fir.push_back(optimal_fir(kernel_, radius_, a, hist, rate_hz, p));
        }
        if (selected_) {
          Work& w = work_;
          const auto cs = static_cast<std::size_t>(c_);
          w.bank.clear();
          int start = 0;
          double nearest = 1e300;
          int e = 0;
          for (double noise : {1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2}) {
            CartoonFilterParams q = p;
            q.live_model_noise = noise;
            w.bank.push_back(optimal_fir(kernel_, radius_, look_, hist, rate_hz, q).w);
            const double d =
                std::abs(std::log(noise) - std::log(std::max(p.live_model_noise, 1e-12)));
            if (d < nearest) {
              nearest = d;
              start = e;
            }
            ++e;
          }
          // Every channel starts with the expert nearest the configured model.
          w.chosen.assign(cs, start);

          w.score.assign(w.bank.size() * cs, 0.0);
          const std::vector<double>& w0 = w.bank[static_cast<std::size_t>(start)];
          w.taps.assign(w0.size() * cs, 0.0);
          for (std::size_t k = 0; k < w0.size(); ++k) {
            std::fill_n(w.taps.begin() + static_cast<std::ptrdiff_t>(k * cs), c_, w0[k]);
          }
          w.scored_to = 0;
          w.select_forget = std::exp(-1.0 / (p.live_select_memory_s * rate_hz));
        }
        if (adaptive_) {
          Work& w = work_;
          w.solver.configure(kernel_, radius_, look_, hist);
          const auto cs = static_cast<std::size_t>(c_);
          w.acov.assign(static_cast<std::size_t>(w.solver.lags()) * cs, 0.0);
          // Every channel starts from the fixed optimal FIR.
          const FoldedKernel& prior = w.fir[static_cast<std::size_t>(look_)];
          w.taps.assign(prior.w.size() * cs, 0.0);
          for (std::size_t k = 0; k < prior.w.size(); ++k) {
            std::fill_n(w.taps.begin() + static_cast<std::ptrdiff_t>(k * cs), c_, prior.w[k]);
          }
          w.updated_to = 0;
          w.folded_frames = 0;
          w.weight = 0.0;
          w.solved = 0;
          const auto lags = static_cast<std::size_t>(w.solver.lags());
          w.dring.assign((lags + 1) * cs, 0.0);
          w.msq.assign(cs, 0.0);
          w.med.assign(lags, 0.0);
          w.mix.assign(lags, 0.0);
          // The model's covariance K (noise included) gives Δ's autocovariance
          // 2K(h) − K(h−1) − K(h+1).
          auto model = [&](int h) {
            return model_covariance(p.live_model_order, p.live_model_timescale_s, h / rate_hz) +
                   (h == 0 ? p.live_model_noise : 0.0);
          };
          w.prior_acf.resize(lags);
          for (std::size_t h = 0; h < lags; ++h) {
            const int hi = static_cast<int>(h);
            w.prior_acf[h] = 2.0 * model(hi) - model(std::abs(hi - 1)) - model(hi + 1);
          }
          const double p0 = w.prior_acf[0];
          for (double& v : w.prior_acf) v /= p0;
          w.prior_frames = p.live_adapt_prior_s * rate_hz;
          w.forget = std::exp(-1.0 / (p.live_adapt_memory_s * rate_hz));
          w.taper.resize(static_cast<std::size_t>(w.solver.lags()));
          for (std::size_t h = 0; h < w.taper.size(); ++h) {
            w.taper[h] = std::pow(w.forget, 0.5 * static_cast<double>(h));
          }
          w.refresh = std::max(1.0, p.live_adapt_refresh_s * rate_hz);
          w.warmup = std::max<std::int64_t>(2 * w.solver.lags(),
                                            std::llround(p.live_adapt_warmup_s * rate_hz));
        }
      }
      work_.live_fold = true;
    }
  }

  void run(std::int64_t t, std::int64_t known_end, const RowFn& row, double* out) {
    const std::size_t taps = static_cast<std::size_t>(2 * radius_ + 1);
    const auto cs = static_cast<std::size_t>(c_);
    if (fir_mode_) {
      if (adaptive_) adapt(known_end, row);
      if (selected_) select(known_end, row);
      // The optimal FIR for the lookahead actually available (less than look_ only at the
      // stream's end); before frame 0 the samples are the point reflection.
      const FoldedKernel& f = work_.fir[static_cast<std::size_t>(known_end - t)];
      for (int c = 0; c < c_; ++c) out[c] = 0.0;
      if ((adaptive_ || selected_) && known_end == t + look_ && t + f.omin >= 0) {
        // Steady state: each channel's own FIR.
        const double* taps = work_.taps.data();
        for (std::size_t k = 0; k < f.w.size(); ++k) {
          const double* r = row(t + f.omin + static_cast<std::int64_t>(k));
          const double* wk = taps + k * cs;
          for (int c = 0; c < c_; ++c) out[c] += wk[c] * r[c];
        }
      } else if (t + f.omin >= 0) {
        for (std::size_t k = 0; k < f.w.size(); ++k) {
          const double w = f.w[k];
          const double* r = row(t + f.omin + static_cast<std::int64_t>(k));
          for (int c = 0; c < c_; ++c) out[c] += w * r[c];
        }
      } else {
        scratch_.resize((taps + 3) * cs);
        have_fit_ = false;
        for (std::size_t k = 0; k < f.w.size(); ++k) {
          const double w = f.w[k];
          const std::int64_t i = t + f.omin + static_cast<std::int64_t>(k);
          for (int c = 0; c < c_; ++c) out[c] += w * ext(i, c, known_end, row);
        }
      }
      const double* centre = row(t);
      for (int c = 0; c < c_; ++c) out[c] = centre[c] - out[c];
      return;
    }
    if (mode_ == FilterMode::kLive && known_end == t + look_ && t + work_.folded.omin >= 0) {
      // Steady state: the folded causal FIR (same values as predicting then convolving).
      const FoldedKernel& f = work_.folded;
      for (int c = 0; c < c_; ++c) out[c] = 0.0;
      for (std::size_t k = 0; k < f.w.size(); ++k) {
        const double w = f.w[k];
        const double* r = row(t + f.omin + static_cast<std::int64_t>(k));
        for (int c = 0; c < c_; ++c) out[c] += w * r[c];
      }
      const double* centre = row(t);
      for (int c = 0; c < c_; ++c) out[c] = centre[c] - out[c];
      return;
    }
    // scratch: [taps rows of boundary samples][3 rows of fit coefficients]
    scratch_.resize((taps + 3) * cs);
    rows_.resize(taps);
    have_fit_ = false;
    for (std::size_t k = 0; k < taps; ++k) {
      const std::int64_t i = t - radius_ + static_cast<std::int64_t>(k);
      if (i >= 0 && i <= known_end) {
        rows_[k] = row(i);
      } else {
        double* dst = scratch_.data() + k * cs;
        for (int c = 0; c < c_; ++c) dst[c] = ext(i, c, known_end, row);
        rows_[k] = dst;
      }
    }
    const double* centre = row(t);
    for (int c = 0; c < c_; ++c) out[c] = 0.0;
    for (std::size_t k = 0; k < taps; ++k) {
      const double w = kernel_[k];
      const double* r = rows_[k];
      for (int c = 0; c < c_; ++c) out[c] += w * r[c];
    }
    for (int c = 0; c < c_; ++c) out[c] = centre[c] - out[c];
  }

 private:
  // Extended sample i of channel c: point reflection before 0, and after known_end either
  // reflection (review: known_end is the clip's last frame) or the predictive line (live).
  double ext(std::int64_t i, int c, std::int64_t known_end, const RowFn& row) {
    if (known_end == 0) return row(0)[c];
    if (i < 0) return 2.0 * row(0)[c] - ext(-i, c, known_end, row);
    if (i <= known_end) return row(i)[c];
    if (mode_ == FilterMode::kReview) {
      return 2.0 * row(known_end)[c] - ext(2 * known_end - i, c, known_end, row);
    }
    if (!have_fit_) fit(known_end, row);
    const auto cs = static_cast<std::size_t>(c_);
    const std::size_t base = static_cast<std::size_t>(2 * radius_ + 1) * cs;
    const double x = static_cast<double>(i - known_end);
    const auto ci = static_cast<std::size_t>(c);
    return scratch_[base + ci] + x * (scratch_[base + cs + ci] + x * scratch_[base + 2 * cs + ci]);
  }

  // kAdaptiveFir: folds the velocities Δ(m) = f(m) − f(m−1) up to m = known_end − delay into the
  // autocovariance, each once and in order whichever form runs, winsorised at kClip times the
  // channel's running RMS velocity (before any is known: 1.4826 × the median |Δ| of the `delay`
  // velocities that follow, which the delay makes available), so that an isolated jump (a T-pose
  // first frame, a marker swap) does not read as white velocity for the whole memory. Then
  // re-solves channel FIRs in turn, C·(frames)/refresh of them so far, once warm.
  void adapt(std::int64_t known_end, const RowFn& row) {
    constexpr double kClip = 4.0;
    Work& w = work_;
    const int lags = w.solver.lags();
    const std::int64_t delay = lags;
    const auto cs = static_cast<std::size_t>(c_);
    const auto ring = static_cast<std::int64_t>(lags + 1);
    // After a parameter change mid-stream only the frames the ring still holds are folded in.
    const std::int64_t from = std::max({w.updated_to + 1, std::int64_t{1},
                                        known_end - delay - static_cast<std::int64_t>(lags) - 1});
    for (std::int64_t m = from; m <= known_end - delay; ++m) {
      const double* a = row(m);
      const double* b = row(m - 1);
      double* dm = w.dring.data() + static_cast<std::size_t>(m % ring) * cs;
      for (int c = 0; c < c_; ++c) {
        const double d = a[c] - b[c];
        double scale = 0.0;
        if (w.weight >= static_cast<double>(delay)) {
          scale = std::sqrt(w.msq[static_cast<std::size_t>(c)] / w.weight);
        } else {
          for (std::int64_t j = 0; j < delay; ++j) {
            w.med[static_cast<std::size_t>(j)] = std::abs(row(m + j)[c] - row(m + j - 1)[c]);
          }
          auto mid = w.med.begin() + static_cast<std::ptrdiff_t>(delay / 2);
          std::nth_element(w.med.begin(), mid, w.med.end());
          scale = 1.4826 * *mid;
        }
        const double lim = kClip * scale;
        dm[c] = std::clamp(d, -lim, lim);
      }
      if (w.folded_frames == 0) w.first_folded = m;
      const int hmax = static_cast<int>(std::min<std::int64_t>(lags - 1, m - w.first_folded));
      for (int h = 0; h < lags; ++h) {
        double* g = w.acov.data() + static_cast<std::size_t>(h) * cs;
        if (h > hmax) {
          for (std::size_t ci = 0; ci < cs; ++ci) g[ci] *= w.forget;
          continue;
        }
        const double* dh = w.dring.data() + static_cast<std::size_t>((m - h) % ring) * cs;
        for (int c = 0; c < c_; ++c) g[c] = w.forget * g[c] + dm[c] * dh[c];
      }
      for (int c = 0; c < c_; ++c) {
        w.msq[static_cast<std::size_t>(c)] =
            w.forget * w.msq[static_cast<std::size_t>(c)] + dm[c] * dm[c];
      }
      w.weight = w.forget * w.weight + 1.0;
      ++w.folded_frames;
      if (w.folded_frames >= w.warmup) {
        const auto target = static_cast<std::int64_t>(
            std::floor(static_cast<double>(w.folded_frames - w.warmup + 1) * c_ / w.refresh));
        for (; w.solved < target; ++w.solved) {
          const auto c = static_cast<std::size_t>(w.solved % c_);
          // Normalised, tapered autocorrelation mixed with the model prior's, weighted by the
          // effective number of frames behind each.
          const double g0 = w.acov[c];
          const double prior = w.prior_frames;
          const double own = g0 > 1e-280 && std::isfinite(g0) ? w.weight : 0.0;
          if (own + prior <= 0.0) continue;
          for (int h = 0; h < lags; ++h) {
            const double emp = own > 0.0 ? w.taper[static_cast<std::size_t>(h)] *
                                               w.acov[static_cast<std::size_t>(h) * cs + c] / g0
                                         : 0.0;
            w.mix[static_cast<std::size_t>(h)] =
                (own * emp + prior * w.prior_acf[static_cast<std::size_t>(h)]) / (own + prior);
          }
          w.solver.solve(w.mix.data(), 1, loading_, w.taps.data() + c, cs);
        }
      }
      w.updated_to = m;
    }
  }

  // kSelectedFir: for every frame τ = known_end − L whose review output is now known (each once,
  // in order), scores every expert of the bank on every channel by its squared error against
  // that output (exponential forgetting), and switches each channel to its best expert.
  void select(std::int64_t known_end, const RowFn& row) {
    Work& w = work_;
    const auto cs = static_cast<std::size_t>(c_);
    const std::int64_t hist = static_cast<std::int64_t>(w.bank[0].size()) - look_ - 1;
    const std::int64_t reach = std::max<std::int64_t>(hist, radius_);
    const std::int64_t from =
        std::max({w.scored_to + 1, reach, known_end - radius_ - 2 * reach - 2});
    const std::size_t nb = w.bank.size();
    const std::size_t ntap = w.bank[0].size();
    for (std::int64_t tau = from; tau + radius_ <= known_end; ++tau) {
      // Review output (the kernel part) per channel into mix-sized scratch.
      scratch_.assign((nb + 1) * cs, 0.0);
      double* y = scratch_.data();
      for (int o = -radius_; o <= radius_; ++o) {
        const double kv = kernel_[static_cast<std::size_t>(o + radius_)];
        const double* r = row(tau + o);
        for (int c = 0; c < c_; ++c) y[c] += kv * r[c];
      }
      for (std::size_t b = 0; b < nb; ++b) {
        double* yb = scratch_.data() + (b + 1) * cs;
        const std::vector<double>& wb = w.bank[b];
        for (std::size_t k = 0; k < ntap; ++k) {
          const double wv = wb[k];
          const double* r = row(tau - hist + static_cast<std::int64_t>(k));
          for (int c = 0; c < c_; ++c) yb[c] += wv * r[c];
        }
        double* sb = w.score.data() + b * cs;
        for (int c = 0; c < c_; ++c) {
          const double err = yb[c] - y[c];
          const double v = w.select_forget * sb[c] + err * err;
          sb[c] = std::isfinite(v) ? v : sb[c];
        }
      }
      for (std::size_t c = 0; c < cs; ++c) {
        int best = w.chosen[c];
        for (std::size_t b = 0; b < nb; ++b) {
          if (w.score[b * cs + c] < w.score[static_cast<std::size_t>(best) * cs + c]) {
            best = static_cast<int>(b);
          }
        }
        choose(c, best);
      }
      w.scored_to = tau;
    }
  }

  void choose(std::size_t c, int expert) {
    Work& w = work_;
    if (expert == w.chosen[c]) return;
    w.chosen[c] = expert;
    const auto cs = static_cast<std::size_t>(c_);
    const std::vector<double>& wb = w.bank[static_cast<std::size_t>(expert)];
    for (std::size_t k = 0; k < wb.size(); ++k) w.taps[k * cs + c] = wb[k];
  }

  // Least-squares polynomial (degree 1 or 2) through the last fit_ samples, in x = i − known_end;
  // stores its coefficients per channel. The design matrix is shared by every channel.
  void fit(std::int64_t known_end, const RowFn& row) {
    const std::int64_t first = std::max<std::int64_t>(0, known_end - fit_ + 1);
    const int n = static_cast<int>(known_end - first + 1);
    const int terms = std::min(degree_ + 1, n);
    Eigen::MatrixXd v(n, terms);
    for (int r = 0; r < n; ++r) {
      const double x = static_cast<double>(first + r - known_end);
      double xp = 1.0;
      for (int d = 0; d < terms; ++d) {
        v(r, d) = xp;
        xp *= x;
      }
    }
    // Rows of the pseudo-inverse: coefficient d = Σ_r pinv(d, r)·f_r.
    const Eigen::MatrixXd pinv = (v.transpose() * v).ldlt().solve(v.transpose());
    const auto cs = static_cast<std::size_t>(c_);
    double* coef = scratch_.data() + static_cast<std::size_t>(2 * radius_ + 1) * cs;
    std::fill(coef, coef + 3 * cs, 0.0);
    for (int r = 0; r < n; ++r) {
      const double* f = row(first + r);
      for (int d = 0; d < terms; ++d) {
        const double w = pinv(d, r);
        double* cd = coef + static_cast<std::size_t>(d) * cs;
        for (int c = 0; c < c_; ++c) cd[c] += w * f[c];
      }
    }
    have_fit_ = true;
  }

  int c_;
  int radius_;
  int look_;
  FilterMode mode_;
  bool fir_mode_;
  bool adaptive_;
  bool selected_;
  double loading_;
  int fit_;
  int degree_;
  const std::vector<double>& kernel_;
  Work& work_;
  std::vector<double>& scratch_;
  std::vector<const double*>& rows_;
  bool have_fit_ = false;
};

}  // namespace

std::vector<double> live_optimal_fir(const CartoonFilterParams& params, double rate_hz,
                                     int available) {
  const int radius = kernel_radius(params, rate_hz);
  if (available < 0 || available > lookahead_frames(params, rate_hz) ||
      params.mode != FilterMode::kLive) {
    throw std::invalid_argument(
        "live_optimal_fir: needs live mode and 0 <= available <= lookahead");
  }
  return optimal_fir(log_kernel(params, rate_hz), radius, available,
                     live_history_frames(params, rate_hz), rate_hz, params)
      .w;
}

Eigen::MatrixXd cartoon_filter(const Eigen::MatrixXd& samples, double rate_hz,
                               const CartoonFilterParams& params) {
  const int radius = kernel_radius(params, rate_hz);
  const int look = lookahead_frames(params, rate_hz);
  const std::vector<double> kernel = log_kernel(params, rate_hz);
  const std::int64_t frames = samples.rows();
  const int channels = static_cast<int>(samples.cols());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> in = samples;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> out(samples.rows(),
                                                                             samples.cols());
  if (frames == 0) return out;
  auto row = [&](std::int64_t i) { return in.data() + i * channels; };
  Work work;
  CartoonFilterParams resolved = params;
  resolved.live_fit_frames = live_fit_frames(params, rate_hz);
  FrameFilter<decltype(row)> f(channels, radius, look, resolved, rate_hz, kernel, work);
  for (std::int64_t t = 0; t < frames; ++t) {
    const std::int64_t known_end = std::min<std::int64_t>(t + look, frames - 1);
    f.run(t, known_end, row, out.data() + t * channels);
  }
  return out;
}

StreamingCartoonFilter::StreamingCartoonFilter(int channels, double rate_hz,
                                               CartoonFilterParams params)
    : channels_(channels), rate_hz_(rate_hz), params_(params) {
  if (channels <= 0) throw std::invalid_argument("cartoon filter: channels must be positive");
  configure();
}

void StreamingCartoonFilter::configure() {
  radius_ = kernel_radius(params_, rate_hz_);
  lookahead_ = filter::lookahead_frames(params_, rate_hz_);
  kernel_ = log_kernel(params_, rate_hz_);
  work_ = std::make_shared<Work>();
  resolved_ = params_;
  resolved_.live_fit_frames = filter::live_fit_frames(params_, rate_hz_);
  // Enough for the kernel, and for the adaptive predictors' catch-up after a parameter change
  // (kAdaptiveFir reaches 2·(H+L)+2 frames back, kSelectedFir L+3·max(H, L)+2).
  const int hist = filter::live_history_frames(params_, rate_hz_);
  const std::int64_t needed =
      std::max({2 * radius_, 2 * (hist + radius_) + 2, radius_ + 3 * std::max(hist, radius_) + 2}) +
      lookahead_ + resolved_.live_fit_frames + 4;
  if (needed > capacity_) {
    // Grow the ring, keeping the frames it holds.
    std::vector<double> grown(static_cast<std::size_t>(needed * channels_));
    const std::int64_t first = std::max<std::int64_t>(0, pushed_ - capacity_);
    for (std::int64_t i = first; i < pushed_; ++i) {
      std::copy_n(row(i), channels_, grown.data() + (i % needed) * channels_);
    }
    ring_ = std::move(grown);
    capacity_ = needed;
  }
}

const double* StreamingCartoonFilter::row(std::int64_t i) const {
  const std::int64_t oldest = std::max<std::int64_t>(0, pushed_ - capacity_);
  i = std::clamp(i, oldest, pushed_ - 1);
  return ring_.data() + (i % capacity_) * channels_;
}

void StreamingCartoonFilter::emit(std::int64_t t, std::int64_t known_end, bool,
                                  std::span<double> out) {
  auto rowfn = [this](std::int64_t i) { return row(i); };
  FrameFilter<decltype(rowfn)> f(channels_, radius_, lookahead_, resolved_, rate_hz_, kernel_,
                                 *static_cast<Work*>(work_.get()));
  f.run(t, known_end, rowfn, out.data());
}

bool StreamingCartoonFilter::push(std::span<const double> in, std::span<double> out) {
  if (finished_) throw std::logic_error("StreamingCartoonFilter: push after drain (call reset)");
  if (in.size() != static_cast<std::size_t>(channels_) ||
      out.size() != static_cast<std::size_t>(channels_)) {
    throw std::invalid_argument("StreamingCartoonFilter: frame size != channels");
  }
  if (has_pending_) {
    params_ = pending_;
    has_pending_ = false;
    configure();
  }
  std::copy(in.begin(), in.end(), ring_.data() + (pushed_ % capacity_) * channels_);
  ++pushed_;
  const std::int64_t newest = pushed_ - 1;
  const std::int64_t t = newest - lookahead_;
  if (t < emitted_) return false;
  if (t > emitted_) {
    skipped_ += t - emitted_;
    emitted_ = t;
  }
  emit(t, newest, false, out);
  ++emitted_;
  return true;
}

bool StreamingCartoonFilter::drain(std::span<double> out) {
  if (out.size() != static_cast<std::size_t>(channels_)) {
    throw std::invalid_argument("StreamingCartoonFilter: frame size != channels");
  }
  finished_ = true;
  if (emitted_ >= pushed_) return false;
  emit(emitted_, pushed_ - 1, true, out);
  ++emitted_;
  return true;
}

void StreamingCartoonFilter::set_params(const CartoonFilterParams& params) {
  validate(params, rate_hz_);
  pending_ = params;
  has_pending_ = true;
}

void StreamingCartoonFilter::reset() {
  if (has_pending_) {
    params_ = pending_;
    has_pending_ = false;
  }
  pushed_ = 0;
  emitted_ = 0;
  skipped_ = 0;
  finished_ = false;
  configure();
}

}  // namespace toonstage::filter
