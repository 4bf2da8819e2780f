#include "core/filter/cartoon_filter.hpp"

#include <gtest/gtest.h>

#include <Eigen/QR>

#include <cmath>
#include <random>
#include <vector>

using namespace toonstage::filter;

namespace {

Eigen::MatrixXd random_walk(int frames, int channels, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd m(frames, channels);
  for (int c = 0; c < channels; ++c) {
    double v = n(rng) * 10.0;
    for (int t = 0; t < frames; ++t) {
      v += n(rng);
      m(t, c) = v;
    }
  }
  return m;
}

Eigen::MatrixXd stream(const Eigen::MatrixXd& in, double rate, const CartoonFilterParams& p,
                       std::vector<std::int64_t>* indices = nullptr) {
  StreamingCartoonFilter f(static_cast<int>(in.cols()), rate, p);
  Eigen::MatrixXd out(in.rows(), in.cols());
  std::vector<double> frame(static_cast<std::size_t>(in.cols()));
  std::vector<double> result(frame.size());
  std::int64_t expected = 0;
  auto store = [&] {
    EXPECT_EQ(f.output_frame(), expected);
    if (indices) indices->push_back(f.output_frame());
    for (int c = 0; c < in.cols(); ++c)
      out(f.output_frame(), c) = result[static_cast<std::size_t>(c)];
    ++expected;
  };
  for (int t = 0; t < in.rows(); ++t) {
    for (int c = 0; c < in.cols(); ++c) frame[static_cast<std::size_t>(c)] = in(t, c);
    if (f.push(frame, result)) {
      EXPECT_EQ(f.output_frame(), t - f.lookahead_frames());
      store();
    }
  }
  while (f.drain(result)) store();
  EXPECT_EQ(expected, in.rows());
  return out;
}

CartoonFilterParams params(double sigma, double amp, FilterMode mode = FilterMode::kReview) {
  CartoonFilterParams p;
  p.sigma_s = sigma;
  p.amplitude = amp;
  p.mode = mode;
  return p;
}

}  // namespace

TEST(LogKernel, SumsToZeroAndIsSymmetric) {
  const auto k = log_kernel(params(0.05, 1.0), 120.0);
  ASSERT_EQ(k.size(), 2u * 18u + 1u);  // ceil(3·0.05·120) = 18
  double sum = 0.0;
  for (double v : k) sum += v;
  EXPECT_NEAR(sum, 0.0, 1e-15);
  for (std::size_t i = 0; i < k.size(); ++i) EXPECT_DOUBLE_EQ(k[i], k[k.size() - 1 - i]);
  EXPECT_LT(k[18], 0.0);  // centre lobe of σ²G'' is negative
}

TEST(CartoonFilter, ConstantsAndRampsUnchangedEverywhere) {
  const int frames = 200;
  Eigen::MatrixXd in(frames, 2);
  for (int t = 0; t < frames; ++t) {
    in(t, 0) = 3.5;
    in(t, 1) = -2.0 + 0.25 * t;
  }
  for (auto mode : {FilterMode::kReview, FilterMode::kLive}) {
    const Eigen::MatrixXd out = cartoon_filter(in, 120.0, params(0.05, 2.0, mode));
    EXPECT_LT((out - in).cwiseAbs().maxCoeff(), 1e-9) << to_string(mode);
  }
  for (auto predictor :
       {LivePredictor::kPolynomial, LivePredictor::kAdaptiveFir, LivePredictor::kSelectedFir}) {
    auto p = params(0.05, 2.0, FilterMode::kLive);
    p.live_predictor = predictor;
    const Eigen::MatrixXd out = cartoon_filter(in, 120.0, p);
    EXPECT_LT((out - in).cwiseAbs().maxCoeff(), 1e-9) << to_string(predictor);
  }
}

TEST(CartoonFilter, ZeroAmplitudeIsIdentity) {
  const Eigen::MatrixXd in = random_walk(150, 3, 1);
  const Eigen::MatrixXd out = cartoon_filter(in, 100.0, params(0.08, 0.0));
  EXPECT_EQ((out - in).cwiseAbs().maxCoeff(), 0.0);
}

TEST(CartoonFilter, StepGainsAnticipationAndFollowThrough) {
  const double rate = 240.0;
  const int frames = 480;
  Eigen::MatrixXd in = Eigen::MatrixXd::Zero(frames, 1);
  for (int t = frames / 2; t < frames; ++t) in(t, 0) = 1.0;
  const double sigma = 0.05;
  const double amp = 1.0;
  const Eigen::MatrixXd out = cartoon_filter(in, rate, params(sigma, amp));
  const int before = frames / 2 - static_cast<int>(sigma * rate);  // −σ from the step
  const int after = frames / 2 + static_cast<int>(sigma * rate);
  // Expected lobe: A·σ·G'(σ) = A·e^{-1/2}/√(2π) ≈ 0.242 (half a sample off: the step sits
  // between frames).
  EXPECT_LT(out(before, 0), -0.2);
  EXPECT_GT(out(after, 0), 1.2);
  EXPECT_NEAR(out.col(0).minCoeff(), -0.242, 0.01);
  EXPECT_NEAR(out.col(0).maxCoeff(), 1.242, 0.01);
  // Far from the step the signal is untouched.
  EXPECT_NEAR(out(10, 0), 0.0, 1e-12);
  EXPECT_NEAR(out(frames - 10, 0), 1.0, 1e-12);
}

TEST(CartoonFilter, FirstAndLastFramesPassUnchanged) {
  const Eigen::MatrixXd in = random_walk(90, 4, 2);
  const Eigen::MatrixXd out = cartoon_filter(in, 120.0, params(0.05, 3.0));
  EXPECT_NEAR((out.row(0) - in.row(0)).cwiseAbs().maxCoeff(), 0.0, 1e-9);
  EXPECT_NEAR((out.row(89) - in.row(89)).cwiseAbs().maxCoeff(), 0.0, 1e-9);
  // And the filter stays bounded near the ends: no sample moves more than A·(range).
  const double range = (in.colwise().maxCoeff() - in.colwise().minCoeff()).maxCoeff();
  EXPECT_LT((out - in).cwiseAbs().maxCoeff(), 3.0 * range);
}

TEST(CartoonFilter, FrameRateIndependent) {
  // The same smooth signal sampled at 120 and 240 Hz filters to the same curve.
  auto signal = [](double t) { return std::sin(2.0 * 3.14159 * 1.5 * t) + 0.3 * t; };
  Eigen::MatrixXd a(240, 1);
  Eigen::MatrixXd b(480, 1);
  for (int i = 0; i < 240; ++i) a(i, 0) = signal(i / 120.0);
  for (int i = 0; i < 480; ++i) b(i, 0) = signal(i / 240.0);
  const auto fa = cartoon_filter(a, 120.0, params(0.05, 1.0));
  const auto fb = cartoon_filter(b, 240.0, params(0.05, 1.0));
  double worst = 0.0;
  for (int i = 30; i < 210; ++i) worst = std::max(worst, std::abs(fa(i, 0) - fb(2 * i, 0)));
  // The filter adds ~0.1 of exaggeration at 1.5 Hz; the two rates agree to a few 1e-4.
  EXPECT_GT((fa - a).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_LT(worst, 5e-3);
}

TEST(StreamingCartoonFilter, MatchesBatchReview) {
  for (int frames : {1, 2, 5, 17, 40, 300}) {
    const Eigen::MatrixXd in = random_walk(frames, 5, 10u + static_cast<unsigned>(frames));
    const auto p = params(0.05, 1.5);
    const Eigen::MatrixXd batch = cartoon_filter(in, 120.0, p);
    const Eigen::MatrixXd streamed = stream(in, 120.0, p);
    EXPECT_LT((batch - streamed).cwiseAbs().maxCoeff(), 1e-9) << frames << " frames";
  }
}

TEST(StreamingCartoonFilter, MatchesBatchLive) {
  for (auto predictor : {LivePredictor::kPolynomial, LivePredictor::kOptimalFir,
                         LivePredictor::kAdaptiveFir, LivePredictor::kSelectedFir}) {
    for (int frames : {1, 3, 30, 250, 700}) {
      const Eigen::MatrixXd in = random_walk(frames, 4, 99u + static_cast<unsigned>(frames));
      auto p = params(0.04, 1.0, FilterMode::kLive);
      p.live_predictor = predictor;
      const Eigen::MatrixXd batch = cartoon_filter(in, 120.0, p);
      const Eigen::MatrixXd streamed = stream(in, 120.0, p);
      EXPECT_EQ((batch - streamed).cwiseAbs().maxCoeff(), 0.0)
          << frames << " frames, " << to_string(predictor);
    }
  }
}

TEST(StreamingCartoonFilter, LiveLookaheadIsAtMostTwoFrames) {
  auto p = params(0.1, 1.0, FilterMode::kLive);
  StreamingCartoonFilter f(3, 120.0, p);
  EXPECT_EQ(f.lookahead_frames(), 2);
  p.live_lookahead_frames = 0;
  StreamingCartoonFilter g(3, 120.0, p);
  EXPECT_EQ(g.lookahead_frames(), 0);
  p.mode = FilterMode::kReview;
  StreamingCartoonFilter h(3, 120.0, p);
  EXPECT_EQ(h.lookahead_frames(), 36);
}

TEST(StreamingCartoonFilter, LiveApproximatesReviewOnSmoothMotion) {
  Eigen::MatrixXd in(600, 1);
  for (int i = 0; i < 600; ++i) in(i, 0) = std::sin(2.0 * 3.14159 * 0.8 * i / 120.0);
  const auto review = cartoon_filter(in, 120.0, params(0.05, 1.0));
  const double exaggeration = (review - in).cwiseAbs().maxCoeff();
  EXPECT_GT(exaggeration, 0.01);
  // A parabola through the recent samples carries the curvature the LoG responds to; a line
  // cannot, so the quadratic prediction must be clearly better.
  double errors[3] = {0, 0, 0};
  for (int degree : {1, 2}) {
    auto p = params(0.05, 1.0, FilterMode::kLive);
    p.live_predictor = LivePredictor::kPolynomial;
    p.live_fit_degree = degree;
    p.live_fit_frames = 12;
    const auto live = cartoon_filter(in, 120.0, p);
    const double error = (live - review).block(50, 0, 500, 1).cwiseAbs().maxCoeff();
    errors[degree] = error;
  }
  EXPECT_LT(errors[2], 0.3 * exaggeration);
  EXPECT_LT(errors[2], 0.5 * errors[1]);
}

TEST(StreamingCartoonFilter, SwitchingModeDropsTheDelayAtAFrameBoundary) {
  const Eigen::MatrixXd in = random_walk(200, 2, 5);
  StreamingCartoonFilter f(2, 120.0, params(0.05, 1.0));
  std::vector<double> out(2);
  std::vector<std::int64_t> emitted;
  for (int t = 0; t < 200; ++t) {
    if (t == 100) f.set_params(params(0.05, 1.0, FilterMode::kLive));
    if (t == 150) f.set_params(params(0.05, 1.0, FilterMode::kReview));
    const double frame[2] = {in(t, 0), in(t, 1)};
    if (f.push(frame, out)) {
      emitted.push_back(f.output_frame());
      if (t >= 100 && t < 150) {
        EXPECT_EQ(f.output_frame(), t - 2);
      }
    }
  }
  for (std::size_t i = 1; i < emitted.size(); ++i) EXPECT_GT(emitted[i], emitted[i - 1]);
  EXPECT_EQ(f.skipped_frames(), 18 - 2);
  EXPECT_EQ(f.lookahead_frames(), 18);
  EXPECT_EQ(f.output_frame(), 199 - 18);
}

TEST(StreamingCartoonFilter, ResetStartsANewStream) {
  const Eigen::MatrixXd in = random_walk(60, 3, 7);
  const auto p = params(0.05, 1.0);
  StreamingCartoonFilter f(3, 120.0, p);
  std::vector<double> out(3);
  for (int t = 0; t < 30; ++t) {
    const double frame[3] = {in(t, 0) + 5, in(t, 1), in(t, 2)};
    f.push(frame, out);
  }
  f.reset();
  EXPECT_EQ(f.output_frame(), -1);
  const Eigen::MatrixXd batch = cartoon_filter(in, 120.0, p);
  int t_out = 0;
  for (int t = 0; t < 60; ++t) {
    const double frame[3] = {in(t, 0), in(t, 1), in(t, 2)};
    if (f.push(frame, out)) {
      EXPECT_NEAR(out[0], batch(t_out, 0), 1e-12);
      ++t_out;
    }
  }
}

TEST(CartoonFilterParams, Validated) {
  EXPECT_THROW(validate(params(0.0, 1.0), 120.0), std::invalid_argument);
  EXPECT_THROW(validate(params(0.05, NAN), 120.0), std::invalid_argument);
  EXPECT_THROW(validate(params(0.05, 1.0), 0.0), std::invalid_argument);
  EXPECT_THROW(validate(params(1e6, 1.0), 120.0), std::invalid_argument);
  StreamingCartoonFilter f(2, 120.0, params(0.05, 1.0));
  std::vector<double> wrong(3);
  EXPECT_THROW(f.push(wrong, wrong), std::invalid_argument);
  EXPECT_THROW({ StreamingCartoonFilter g(0, 120.0, params(0.05, 1.0)); }, std::invalid_argument);
}

TEST(StreamingCartoonFilter, LiveModeIsPredictionThenTheCentredKernel) {
  // Reference: for frame t, fit a parabola to the last live_fit_frames samples up to t+2,
  // extend the signal with it and apply the centred kernel.
  const Eigen::MatrixXd in = random_walk(120, 1, 42);
  auto p = params(0.05, 1.3, FilterMode::kLive);
  p.live_predictor = LivePredictor::kPolynomial;
  p.live_fit_degree = 2;
  p.live_fit_frames = 8;
  const Eigen::MatrixXd live = cartoon_filter(in, 120.0, p);
  const auto k = log_kernel(p, 120.0);
  const int L = static_cast<int>(k.size() / 2);
  for (int t : {30, 61, 100}) {
    const int end = t + 2;
    const int n = p.live_fit_frames;
    Eigen::MatrixXd v(n, 3);
    Eigen::VectorXd y(n);
    for (int r = 0; r < n; ++r) {
      const double x = r - n + 1;
      v.row(r) << 1.0, x, x * x;
      y[r] = in(end - n + 1 + r, 0);
    }
    const Eigen::Vector3d c = v.colPivHouseholderQr().solve(y);
    double acc = 0.0;
    for (int o = -L; o <= L; ++o) {
      const int i = t + o;
      const double x = i - end;
      const double s = i <= end ? in(i, 0) : c[0] + c[1] * x + c[2] * x * x;
      acc += k[static_cast<std::size_t>(o + L)] * s;
    }
    EXPECT_NEAR(live(t, 0), in(t, 0) - acc, 1e-9) << t;
  }
}

TEST(LiveOptimalFir, ReproducesConstantsAndRampsAndIsTheKernelWhenNoFutureIsMissing) {
  auto p = params(0.05, 1.0, FilterMode::kLive);
  const auto k = log_kernel(p, 120.0);
  const int L = static_cast<int>(k.size() / 2);
  for (int a = 0; a <= 2; ++a) {
    const auto w = live_optimal_fir(p, 120.0, a);
    ASSERT_EQ(w.size(), static_cast<std::size_t>(L + a + 1));  // offsets −L..a
    double sum = 0.0;
    double moment = 0.0;
    for (std::size_t i = 0; i < w.size(); ++i) {
      sum += w[i];
      moment += (static_cast<double>(i) - L) * w[i];
    }
    EXPECT_NEAR(sum, 0.0, 1e-12) << a;
    EXPECT_NEAR(moment, 0.0, 1e-12) << a;  // Σ o·k = 0 for the symmetric kernel
  }
  // σ small enough that the whole kernel fits in the 2 frames of lookahead: nothing to predict,
  // the live FIR is the centred kernel and live equals review.
  auto q = params(0.005, 1.0, FilterMode::kLive);
  ASSERT_EQ(kernel_radius(q, 120.0), 2);
  const auto kq = log_kernel(q, 120.0);
  const auto wq = live_optimal_fir(q, 120.0, 2);
  ASSERT_EQ(wq.size(), kq.size());
  for (std::size_t i = 0; i < kq.size(); ++i) EXPECT_NEAR(wq[i], kq[i], 1e-10) << i;
  const Eigen::MatrixXd in = random_walk(200, 2, 3);
  auto r = q;
  r.mode = FilterMode::kReview;
  EXPECT_LT((cartoon_filter(in, 120.0, q) - cartoon_filter(in, 120.0, r))
                .block(5, 0, 190, 2)
                .cwiseAbs()
                .maxCoeff(),
            1e-9);
}

TEST(LivePredictors, FiniteAndBoundedOnConstantStepTinyAndNoise) {
  const int frames = 600;
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd in(frames, 5);
  for (int t = 0; t < frames; ++t) {
    in(t, 0) = 7.0;                    // constant
    in(t, 1) = t < 300 ? 0.0 : 1.0;    // step
    in(t, 2) = 1e-300 * (t % 7);       // tiny
    in(t, 3) = n(rng);                 // white noise
    in(t, 4) = t < 200 ? 0.0 : 1e150;  // huge step
  }
  for (auto predictor : {LivePredictor::kPolynomial, LivePredictor::kOptimalFir,
                         LivePredictor::kAdaptiveFir, LivePredictor::kSelectedFir}) {
    auto p = params(0.05, 1.0, FilterMode::kLive);
    p.live_predictor = predictor;
    const Eigen::MatrixXd out = cartoon_filter(in, 120.0, p);
    const Eigen::MatrixXd review = cartoon_filter(in, 120.0, params(0.05, 1.0));
    ASSERT_TRUE(out.allFinite()) << to_string(predictor);
    EXPECT_LT((out.col(0).array() - 7.0).abs().maxCoeff(), 1e-9) << to_string(predictor);
    // The step: overshoot of the same order as the review filter's, settling back to 1.
    EXPECT_LT(out.col(1).cwiseAbs().maxCoeff(), 2.0) << to_string(predictor);
    EXPECT_NEAR(out(frames - 30, 1), 1.0, 1e-6) << to_string(predictor);
    EXPECT_LT(out.col(2).cwiseAbs().maxCoeff(), 1e-298) << to_string(predictor);
    // Noise: live output stays within a few times the input's spread.
    const double spread = in.col(3).cwiseAbs().maxCoeff();
    EXPECT_LT(out.col(3).cwiseAbs().maxCoeff(), 4.0 * spread) << to_string(predictor);
    EXPECT_LT(out.col(4).cwiseAbs().maxCoeff(), 2.0 * 1e150) << to_string(predictor);
    (void)review;
  }
}

TEST(LivePredictors, SelectedFirPicksTheLowNoiseModelOnACleanSignal) {
  // A smooth, noise-free signal: the bank's low-noise FIRs extrapolate it better than the
  // default model; the selection finds that from the past alone and beats the fixed FIR.
  Eigen::MatrixXd in(1200, 1);
  for (int i = 0; i < 1200; ++i) {
    const double t = i / 120.0;
    in(i, 0) = std::sin(2.0 * 3.14159265358979 * 0.7 * t) +
               0.5 * std::sin(2.0 * 3.14159265358979 * 1.3 * t);
  }
  const auto review = cartoon_filter(in, 120.0, params(0.05, 1.0));
  auto p = params(0.05, 1.0, FilterMode::kLive);
  const double fixed = (cartoon_filter(in, 120.0, p) - review).block(600, 0, 550, 1).norm();
  p.live_predictor = LivePredictor::kSelectedFir;
  const double selected = (cartoon_filter(in, 120.0, p) - review).block(600, 0, 550, 1).norm();
  EXPECT_LT(selected, 0.75 * fixed);
}

TEST(LivePredictors, AdaptiveFirLearnsASinusoidBetterThanTheFixedOne) {
  // A pure 2 Hz sinusoid is perfectly predictable from its own past: once the velocity
  // autocovariance has been learnt, the adaptive FIR tracks the review output much more closely
  // than the fixed model FIR.
  Eigen::MatrixXd in(1800, 1);
  for (int i = 0; i < 1800; ++i) in(i, 0) = std::sin(2.0 * 3.14159265358979 * 2.0 * i / 120.0);
  const auto review = cartoon_filter(in, 120.0, params(0.05, 1.0));
  auto p = params(0.05, 1.0, FilterMode::kLive);
  const double fixed = (cartoon_filter(in, 120.0, p) - review).block(1200, 0, 500, 1).norm();
  p.live_predictor = LivePredictor::kAdaptiveFir;
  p.live_adapt_prior_s = 0.25;  // a weak prior, so that the take's own spectrum dominates soon
  const double adaptive = (cartoon_filter(in, 120.0, p) - review).block(1200, 0, 500, 1).norm();
  const double exaggeration = (review - in).block(1200, 0, 500, 1).norm();
  EXPECT_LT(adaptive, 0.5 * fixed);
  EXPECT_LT(adaptive, 0.1 * exaggeration);
}

TEST(StreamingCartoonFilter, SwitchingToTheAdaptivePredictorsMidStream) {
  for (auto predictor : {LivePredictor::kAdaptiveFir, LivePredictor::kSelectedFir}) {
    const Eigen::MatrixXd in = random_walk(400, 3, 8);
    StreamingCartoonFilter f(3, 120.0, params(0.05, 1.0));
    std::vector<double> out(3);
    std::int64_t last = -1;
    for (int t = 0; t < 400; ++t) {
      if (t == 150) {
        auto p = params(0.05, 1.0, FilterMode::kLive);
        p.live_predictor = predictor;
        f.set_params(p);
      }
      if (t == 300) f.set_params(params(0.05, 1.0, FilterMode::kLive));
      const double frame[3] = {in(t, 0), in(t, 1), in(t, 2)};
      if (f.push(frame, out)) {
        EXPECT_GT(f.output_frame(), last);
        last = f.output_frame();
        for (double v : out) EXPECT_TRUE(std::isfinite(v));
        if (t >= 150) {
          EXPECT_EQ(f.output_frame(), t - 2);
        }
      }
    }
    EXPECT_EQ(f.params().live_predictor, LivePredictor::kOptimalFir);
  }
}

TEST(CartoonFilterParams, LivePredictorFieldsValidated) {
  auto p = params(0.05, 1.0, FilterMode::kLive);
  p.live_model_timescale_s = 0.0;
  EXPECT_THROW(validate(p, 120.0), std::invalid_argument);
  p = params(0.05, 1.0, FilterMode::kLive);
  p.live_model_noise = -1.0;
  EXPECT_THROW(validate(p, 120.0), std::invalid_argument);
  p = params(0.05, 1.0, FilterMode::kLive);
  p.live_model_order = 4;
  EXPECT_THROW(validate(p, 120.0), std::invalid_argument);
  p = params(0.05, 1.0, FilterMode::kLive);
  p.live_history_frames = 1;
  EXPECT_THROW(validate(p, 120.0), std::invalid_argument);
  p = params(0.05, 1.0, FilterMode::kLive);
  p.live_adapt_memory_s = NAN;
  EXPECT_THROW(validate(p, 120.0), std::invalid_argument);
  p = params(0.05, 1.0, FilterMode::kLive);
  p.live_adapt_loading = 0.0;
  EXPECT_THROW(validate(p, 120.0), std::invalid_argument);
  EXPECT_STREQ(to_string(LivePredictor::kAdaptiveFir), "adaptive_fir");
}
