#pragma once
// The cartoon animation filter (Wang et al. 2006, used by the paper's §3.2 and §4):
//
//   f̃(t) = f(t) − A·(f ⊗ LoG_σ)(t)
//
// Kernel. LoG_σ is the scale-normalised second derivative of a Gaussian, σ²·G''_σ(τ), so A is
// dimensionless and the result does not depend on the frame rate: a unit step gains an
// anticipation dip and a follow-through overshoot of A·e^{-1/2}/√(2π) ≈ 0.242·A each, at
// ∓σ around the step. Sampled at dt = 1/rate as k[n] = A·σ²·G''(n·dt)·dt for |n| ≤ L with
// L = ceil(support_sigmas·σ·rate) (default support ±3σ), then corrected by a multiple of the
// sampled Gaussian so Σk = 0 exactly: constants and linear ramps pass unchanged.
//
// Clip boundaries. Samples before the first frame and after the last are the point reflection
// of the clip about its end frame (e(−n) = 2f(0) − f(n)), which continues the local value and
// slope. The reflected window is odd about the end frame and the kernel is even, so the first
// and last frames pass through unchanged and nothing explodes there; ramps stay ramps.
//
// Modes.
// - kReview: the centred kernel above, lookahead L = ceil(support_sigmas·σ·rate) frames.
// - kLive:   lookahead of `live_lookahead_frames` a (≤ 2). The output is f(t) − Σ_o w[o]·f(t+o)
//            for o ≤ a only; `live_predictor` says how w stands in for the centred kernel k:
//   kPolynomial   the samples past t+a are predicted by a least-squares polynomial through the
//                 last `live_fit_frames` samples (degree `live_fit_degree`: 1 = line, 2 = parabola)
//                 and the centred kernel is applied; folded, a fixed causal FIR. Exact on
//                 polynomials up to that degree. (The default before issue 14 item 6.)
//   kOptimalFir   (default) w on offsets −H..a (H = `live_history_frames`, default L) minimises the
//                 expected squared difference to the review output, E[(Σ (k − w)·f)²], for f a
//                 Gaussian process with a Matérn covariance (`live_model_order`, time scale
//                 `live_model_timescale_s`) plus white noise (`live_model_noise`, relative),
//                 subject to Σ(k − w) = 0 and Σ o·(k − w) = 0: constants and ramps pass exactly, as
//                 in review mode. One KKT solve when configured; the per-frame cost is the line's.
//                 It is the Wiener (kriging) answer to "what of the review output can 2 frames of
//                 future give": the predicted future is weighted down as far as the model finds it
//                 uncertain. When the whole kernel fits in the lookahead (L ≤ a), w = k.
//   kAdaptiveFir  the same FIR per channel, re-solved (channels in turn, each every
//                 `live_adapt_refresh_s`) from the take's own velocity autocovariance: exponential
//                 forgetting (`live_adapt_memory_s`), velocities winsorised at 4× their running RMS
//                 (so a T-pose frame or a marker swap does not read as noise for the whole memory),
//                 tapered to stay positive semi-definite, mixed with the model's autocorrelation
//                 (`live_adapt_prior_s` seconds' worth) and loaded (`live_adapt_loading`). The
//                 kOptimalFir taps until `live_adapt_warmup_s` of take has been seen.
//   kSelectedFir  per channel, of a bank of kOptimalFir FIRs at model noise 1e-7 … 1e-2, the one
//                 whose output has tracked the review output best (squared error, forgetting
//                 `live_select_memory_s`); each frame's review output is known L frames later, so
//                 the score uses only the past. Starts with the configured model's noise level.
//            Every predictor uses only samples up to t+a. Before frame 0 the samples are the
//            point reflection (any needed past the newest sample come from the polynomial); at
//            the end of a stream (drain, fewer than a frames of future) the kOptimalFir taps for
//            the lookahead actually left are used by every FIR predictor.
//            The model parameters and the adaptive/selection memories were selected on three
//            training clips only (tests/bench/skeletal/filter_modes.cpp --select); the live
//            error on every clip is in docs/performance.md, "Filter modes". Per-frame cost for a
//            96-channel frame (skeletal_bench): ~0.5 µs for the fixed FIRs, ~4.5–5 µs adaptive
//            or selected.
//
// Batch and streaming forms share one per-frame routine and give identical output.
#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace toonstage::filter {

enum class FilterMode { kReview, kLive };

const char* to_string(FilterMode mode);  // "review", "live"

// How live mode stands in for the future the centred kernel needs (see the comment above).
enum class LivePredictor {
  kPolynomial,   // least-squares polynomial through the recent samples, then the centred kernel
  kOptimalFir,   // the causal+lookahead FIR closest to the centred kernel under a motion model
  kAdaptiveFir,  // the same FIR per channel, re-fitted to the take's own recent velocity spectrum
  kSelectedFir,  // per channel, of a bank of kOptimalFir FIRs (model noise levels), the one that
                 // has tracked the review output best over the take's recent past
};

// "polynomial", "optimal_fir", "adaptive_fir", "selected_fir"
const char* to_string(LivePredictor predictor);

struct CartoonFilterParams {
  double sigma_s = 0.05;        // Gaussian σ in seconds, > 0
  double amplitude = 1.0;       // A, dimensionless (0 = identity); negative inverts the effect
  double support_sigmas = 3.0;  // kernel truncated at ±support_sigmas·σ, in [1, 8]
  FilterMode mode = FilterMode::kReview;
  int live_lookahead_frames = 2;  // kLive only, 0..2
  // kLive, kPolynomial (and the boundary extension of the others): samples in the predictive fit
  // (≥ 2), 0 = one σ's worth (at least 3), and the fit's degree (1 = line, 2 = parabola).
  int live_fit_frames = 0;
  int live_fit_degree = 1;
  LivePredictor live_predictor = LivePredictor::kOptimalFir;
  // kOptimalFir only: the motion model (Matérn covariance of smoothness `live_model_order`
  // + 1/2, i.e. 1 = Matérn 3/2, 2 = Matérn 5/2, 3 = squared exponential; time scale in seconds),
  // white measurement noise as a fraction of the signal's variance, and how many past frames the
  // FIR reaches back (0 = the kernel radius L).
  int live_model_order = 2;
  double live_model_timescale_s = 0.7;
  double live_model_noise = 1e-5;
  int live_history_frames = 0;
  // kAdaptiveFir only: memory of the velocity autocovariance estimate (exponential forgetting,
  // seconds), how often each channel's FIR is re-solved (seconds; the channels take turns), and
  // the diagonal loading of the estimate (white velocity noise as a fraction of its variance).
  double live_adapt_memory_s = 2.0;
  double live_adapt_refresh_s = 1.0;
  double live_adapt_loading = 1e-3;
  double live_adapt_prior_s = 4.0;   // weight of the model prior, in seconds of take
  double live_adapt_warmup_s = 1.0;  // history before the first re-solve (at least 2·(H+L) frames)
  // kSelectedFir only: memory of each FIR's tracking error (exponential forgetting, seconds).
  // The bank is the kOptimalFir model at noise levels 1e-7, 1e-6, …, 1e-2 (the model's order and
  // time scale as above).
  double live_select_memory_s = 4.0;
};

// Throws std::invalid_argument naming the bad field (also for a non-positive rate).
void validate(const CartoonFilterParams& params, double rate_hz);

// Half-width L of the centred kernel in frames: ceil(support_sigmas·σ·rate).
int kernel_radius(const CartoonFilterParams& params, double rate_hz);
// Samples of the live predictive fit (resolves live_fit_frames = 0).
int live_fit_frames(const CartoonFilterParams& params, double rate_hz);
// Past frames of the kOptimalFir kernel (resolves live_history_frames = 0).
int live_history_frames(const CartoonFilterParams& params, double rate_hz);

// The kOptimalFir taps w[−H..a] for `available` = a frames of lookahead (0..2): live output is
// f(t) − Σ w[o]·f(t+o). Exposed for tests and the docs' figures.
std::vector<double> live_optimal_fir(const CartoonFilterParams& params, double rate_hz,
                                     int available);
// Frames of future input needed before a frame is emitted (L in review, ≤ 2 in live mode).
int lookahead_frames(const CartoonFilterParams& params, double rate_hz);

// The 2L+1 taps k[−L..L] (amplitude included), Σk = 0.
std::vector<double> log_kernel(const CartoonFilterParams& params, double rate_hz);

// Batch form over a whole clip: `samples` is frames × channels; returns the same shape. In live
// mode every frame sees only the samples up to t + live_lookahead_frames, as the stream would.
Eigen::MatrixXd cartoon_filter(const Eigen::MatrixXd& samples, double rate_hz,
                               const CartoonFilterParams& params);

// Streaming form over a rolling window: push frame t, get frame t−L out. Emits exactly the batch
// result for a clip of the same frames and parameters (as long as the parameters do not change).
class StreamingCartoonFilter {
 public:
  StreamingCartoonFilter(int channels, double rate_hz, CartoonFilterParams params);

  int channels() const { return channels_; }
  double rate_hz() const { return rate_hz_; }
  const CartoonFilterParams& params() const { return params_; }
  // L of the current parameters.
  int lookahead_frames() const { return lookahead_; }

  // Adds the next input frame (`in`: channels values). When a frame is ready, writes it to `out`
  // and returns true; output_frame() then says which input frame it is.
  bool push(std::span<const double> in, std::span<double> out);
  // End of stream: emits the next pending frame (true) until none is left (false).
  bool drain(std::span<double> out);

  // Takes effect at the next push. If the new L is shorter, the frames that would now be late
  // are skipped (counted in skipped_frames()) so the delay drops at once; if it is longer,
  // push() returns false until the new lookahead has arrived. Output frame indices stay
  // increasing either way. History older than the window kept so far is held at its oldest
  // sample. What kAdaptiveFir / kSelectedFir have learnt restarts from the model (from the frames
  // the window still holds).
  void set_params(const CartoonFilterParams& params);
  // Forgets the stream (the next push is frame 0 of a new one); keeps the parameters.
  void reset();

  // Index (from 0 since construction/reset) of the input frame last written to `out`, or -1.
  std::int64_t output_frame() const { return emitted_ - 1; }
  std::int64_t input_frames() const { return pushed_; }
  std::int64_t skipped_frames() const { return skipped_; }

 private:
  void configure();
  void emit(std::int64_t t, std::int64_t known_end, bool end_is_final, std::span<double> out);
  const double* row(std::int64_t i) const;

  int channels_;
  double rate_hz_;
  CartoonFilterParams params_;
  CartoonFilterParams pending_;
  CartoonFilterParams resolved_;  // params_ with live_fit_frames resolved
  bool has_pending_ = false;
  int radius_ = 0;
  int lookahead_ = 0;
  std::vector<double> kernel_;
  std::vector<double> ring_;  // capacity_ frames of raw input
  std::int64_t capacity_ = 0;
  std::int64_t pushed_ = 0;   // frames pushed
  std::int64_t emitted_ = 0;  // next frame to emit
  std::int64_t skipped_ = 0;
  bool finished_ = false;
  std::shared_ptr<void> work_;  // per-frame scratch (see cartoon_filter.cpp)
};

}  // namespace toonstage::filter
