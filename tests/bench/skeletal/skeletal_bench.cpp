// Per-frame costs of the skeletal pipeline (docs/performance.md, "Skeletal"):
//   filter: streaming LoG over a CMU frame (96 channels), review and live with each predictor
//           (argument 0 = review, 1 + LivePredictor = live), vs re-running the direct convolution
//           over the whole clip for each new frame (what a naive live preview would do);
//   solve:  prefactored sparse stretch solve, 31 joints, 5 constraints, vs a dense least-squares
//           solve of the same problem from scratch per frame;
//   pose path: the whole per-frame pose path of toonstaged at its defaults — markers of the
//           CMU-31 set solved to joints (MarkerSolver), to a rotation for every joint
//           (MarkerPoseSolver), then the stylizer (filter on rotations, FK, effector and
//           elongation constraints, Laplacian solve) — and the stylizer alone on a skeletal
//           (BVH) frame.
// Run: build-*/tests/bench/skeletal/toonstage_skeletal_bench --benchmark_repetitions=5
//      --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>

#include "core/filter/cartoon_filter.hpp"
#include "core/filter/motion_filter.hpp"
#include "core/motion/marker_pose.hpp"
#include "core/motion/marker_set.hpp"
#include "core/stretch/skeletal_stylizer.hpp"
#include "core/stretch/stretch_solver.hpp"

using namespace toonstage;

namespace {

constexpr double kRate = 120.0;
constexpr int kChannels = 96;  // the CMU cgspeed BVH frame
constexpr int kClipFrames = 484;

filter::CartoonFilterParams filter_params(
    filter::FilterMode mode,
    filter::LivePredictor predictor = filter::CartoonFilterParams{}.live_predictor) {
  filter::CartoonFilterParams p;
  p.sigma_s = 0.05;
  p.amplitude = 1.0;
  p.mode = mode;
  p.live_predictor = predictor;
  return p;
}

// Benchmark argument: 0 = review, 1 + predictor = live with that predictor.
filter::CartoonFilterParams params_for(std::int64_t arg) {
  if (arg == 0) return filter_params(filter::FilterMode::kReview);
  return filter_params(filter::FilterMode::kLive, static_cast<filter::LivePredictor>(arg - 1));
}

std::string label_for(std::int64_t arg) {
  if (arg == 0) return "review";
  return std::string("live, ") + filter::to_string(static_cast<filter::LivePredictor>(arg - 1));
}

Eigen::MatrixXd clip_samples(int frames, int channels) {
  Eigen::MatrixXd m(frames, channels);
  for (int t = 0; t < frames; ++t) {
    for (int c = 0; c < channels; ++c) m(t, c) = 30.0 * std::sin(0.05 * t * (1 + c % 7) + c);
  }
  return m;
}

void BM_FilterStreaming(benchmark::State& state) {
  const Eigen::MatrixXd in = clip_samples(kClipFrames, kChannels);
  filter::StreamingCartoonFilter f(kChannels, kRate, params_for(state.range(0)));
  std::vector<double> frame(kChannels), out(kChannels);
  int t = 0;
  for (auto _ : state) {
    for (int c = 0; c < kChannels; ++c) frame[static_cast<std::size_t>(c)] = in(t, c);
    benchmark::DoNotOptimize(f.push(frame, out));
    benchmark::DoNotOptimize(out.data());
    t = (t + 1) % kClipFrames;
  }
  state.SetLabel(label_for(state.range(0)));
}
// review; live with kPolynomial, kOptimalFir, kAdaptiveFir, kSelectedFir.
BENCHMARK(BM_FilterStreaming)->Arg(0)->Arg(1)->Arg(2)->Arg(3)->Arg(4);

// Baseline: every new frame re-filters the whole clip by direct convolution.
void BM_FilterWholeClipPerFrame(benchmark::State& state) {
  const Eigen::MatrixXd in = clip_samples(kClipFrames, kChannels);
  const auto p = filter_params(filter::FilterMode::kReview);
  for (auto _ : state) {
    Eigen::MatrixXd out = filter::cartoon_filter(in, kRate, p);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_FilterWholeClipPerFrame)->Unit(benchmark::kMicrosecond);

// The rotation-aware filter on BVH frames of the CMU skeleton (encode, filter, decode).
void BM_MotionFilterStreaming(benchmark::State& state) {
  const motion::Skeleton hier = motion::skeleton_from_hierarchy(motion::cmu31_marker_set());
  // The CMU channel layout: root 6 channels, every other joint ZXY rotations.
  motion::Skeleton sk;
  using motion::Channel;
  for (int j = 0; j < hier.size(); ++j) {
    std::vector<Channel> ch = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
    if (j == 0)
      ch.insert(ch.begin(), {Channel::kXposition, Channel::kYposition, Channel::kZposition});
    sk.add_joint(hier.joint(j).name, hier.joint(j).parent, Eigen::Vector3d(0, 1, 0), ch);
  }
  const Eigen::MatrixXd in = clip_samples(kClipFrames, sk.channel_count());
  filter::StreamingMotionFilter f(sk, kRate, params_for(state.range(0)));
  std::vector<double> frame(static_cast<std::size_t>(sk.channel_count())), out(frame.size());
  int t = 0;
  for (auto _ : state) {
    for (int c = 0; c < sk.channel_count(); ++c) frame[static_cast<std::size_t>(c)] = in(t, c);
    benchmark::DoNotOptimize(f.push(frame, out));
    t = (t + 1) % kClipFrames;
  }
  state.SetLabel(label_for(state.range(0)));
}
BENCHMARK(BM_MotionFilterStreaming)->Arg(0)->Arg(1)->Arg(2)->Arg(3)->Arg(4);

struct SolveSetup {
  motion::Skeleton skeleton = motion::skeleton_from_hierarchy(motion::cmu31_marker_set());
  stretch::ConstraintSet set;
  std::vector<Eigen::MatrixX3d> poses;
  std::vector<Eigen::MatrixX3d> targets;
  SolveSetup() {
    for (const char* n : {"LeftHand", "RightHand", "LeftFoot", "RightFoot", "Head"}) {
      set.joints.push_back(skeleton.find(n));
      set.weights.push_back(1.0);
    }
    std::mt19937 rng(1);
    std::normal_distribution<double> d(0.0, 1.0);
    for (int i = 0; i < 64; ++i) {
      Eigen::MatrixX3d p(skeleton.size(), 3);
      for (int r = 0; r < p.rows(); ++r) p.row(r) = Eigen::RowVector3d(d(rng), d(rng), d(rng));
      Eigen::MatrixX3d q(5, 3);
      for (int k = 0; k < 5; ++k) q.row(k) = 1.2 * p.row(set.joints[static_cast<std::size_t>(k)]);
      poses.push_back(p);
      targets.push_back(q);
    }
  }
};

void BM_SolveSparsePrefactored(benchmark::State& state) {
  SolveSetup s;
  stretch::StretchSolver solver(s.skeleton);
  if (!solver.set_constraints(s.set).ok()) state.SkipWithError("factorisation failed");
  Eigen::MatrixX3d out;
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(solver.solve(s.poses[i], s.targets[i], out));
    benchmark::DoNotOptimize(out.data());
    i = (i + 1) % s.poses.size();
  }
  state.SetLabel(std::to_string(s.skeleton.size()) + " joints, 5 constraints");
}
BENCHMARK(BM_SolveSparsePrefactored);

// Baseline: the same least squares from scratch per frame, dense QR of the stacked system.
void BM_SolveDenseQR(benchmark::State& state) {
  SolveSetup s;
  const Eigen::SparseMatrix<double> L = stretch::skeletal_laplacian(s.skeleton);
  std::size_t i = 0;
  for (auto _ : state) {
    Eigen::MatrixX3d out = stretch::dense_reference_solve(L, s.poses[i], s.set, s.targets[i], true);
    benchmark::DoNotOptimize(out.data());
    i = (i + 1) % s.poses.size();
  }
}
BENCHMARK(BM_SolveDenseQR);

// A stronger dense baseline: normal equations formed and Cholesky-factorised per frame.
void BM_SolveDenseNormalLLT(benchmark::State& state) {
  SolveSetup s;
  const Eigen::MatrixXd L = Eigen::MatrixXd(stretch::skeletal_laplacian(s.skeleton));
  const int n = static_cast<int>(L.rows());
  std::size_t i = 0;
  for (auto _ : state) {
    const Eigen::MatrixX3d& p = s.poses[i];
    // Root fixed: unknowns 1..n-1.
    const Eigen::MatrixXd Lu = L.rightCols(n - 1);
    Eigen::MatrixXd A = Lu.transpose() * Lu;
    Eigen::MatrixXd b = Lu.transpose() * (L * p - L.col(0) * p.row(0));
    for (std::size_t k = 0; k < s.set.joints.size(); ++k) {
      const int u = s.set.joints[k] - 1;
      A(u, u) += s.set.weights[k];
      b.row(u) += s.set.weights[k] * s.targets[i].row(static_cast<Eigen::Index>(k));
    }
    Eigen::MatrixXd x = A.llt().solve(b);
    benchmark::DoNotOptimize(x.data());
    i = (i + 1) % s.poses.size();
  }
}
BENCHMARK(BM_SolveDenseNormalLLT);

// A moving pose on the CMU set's rest skeleton, its virtual markers per frame.
struct MarkerTake {
  motion::MarkerSet set = motion::cmu31_marker_set();
  motion::Skeleton hierarchy = motion::skeleton_from_hierarchy(set);
  motion::MarkerBinding solve_binding = motion::bind_marker_set(set, hierarchy, 1.0);
  motion::Skeleton rest = motion::MarkerPoseSolver(set, solve_binding).skeleton();
  motion::MarkerBinding truth = motion::bind_marker_set(set, rest, 1.0);
  std::vector<Eigen::MatrixX3d> markers;
  std::vector<std::vector<double>> poses;
  MarkerTake() {
    for (int t = 0; t < kClipFrames; ++t) {
      std::vector<double> f(static_cast<std::size_t>(rest.channel_count()), 0.0);
      f[0] = 0.01 * t;
      f[1] = 0.95 + 0.2 * std::sin(t * 0.05);
      for (int j = 0; j < rest.size(); ++j)
        for (int a = 0; a < 3; ++a)
          f[static_cast<std::size_t>(rest.joint(j).first_channel + (j == 0 ? 3 : 0) + a)] =
              25.0 * std::sin(t * 0.07 + j + a);
      markers.push_back(motion::virtual_markers(truth, f));
      poses.push_back(std::move(f));
    }
  }
};

void BM_PosePathFromMarkers(benchmark::State& state) {
  static const MarkerTake take;
  motion::MarkerSolver solver(take.solve_binding);
  motion::MarkerPoseSolver poser(take.set, take.solve_binding);
  stretch::SkeletalStylizer stylizer(poser.skeleton(), kRate);
  std::vector<std::uint8_t> valid(static_cast<std::size_t>(take.markers[0].rows()), 1);
  motion::JointSolution sol;
  std::vector<double> pose(static_cast<std::size_t>(poser.skeleton().channel_count()), 0.0);
  stretch::StylizedFrame out;
  std::uint64_t calibration = poser.calibration_version();
  std::int64_t t = 0;
  for (auto _ : state) {
    const auto& m = take.markers[static_cast<std::size_t>(t % kClipFrames)];
    solver.solve(m, valid, sol);
    poser.solve(m, valid, sol, pose);
    if (poser.calibration_version() != calibration) {
      calibration = poser.calibration_version();
      stylizer.set_offsets(poser.skeleton());
    }
    // As the daemon's stylize stage: the solve's own rotations go with the angles.
    benchmark::DoNotOptimize(stylizer.push(pose, poser.local_rotations(), t++, out));
  }
  state.counters["joints"] = poser.skeleton().size();
  state.counters["markers"] = static_cast<double>(take.set.markers.size());
}
BENCHMARK(BM_PosePathFromMarkers)->Unit(benchmark::kMicrosecond);

// Its two solve steps alone: markers -> joint positions, and joint positions -> rotations.
void BM_PoseSolveSteps(benchmark::State& state) {
  static const MarkerTake take;
  motion::MarkerSolver solver(take.solve_binding);
  motion::MarkerPoseSolver poser(take.set, take.solve_binding);
  std::vector<std::uint8_t> valid(static_cast<std::size_t>(take.markers[0].rows()), 1);
  std::vector<motion::JointSolution> sols(kClipFrames);
  for (int t = 0; t < kClipFrames; ++t)
    solver.solve(take.markers[static_cast<std::size_t>(t)], valid,
                 sols[static_cast<std::size_t>(t)]);
  std::vector<double> pose(static_cast<std::size_t>(poser.skeleton().channel_count()), 0.0);
  motion::JointSolution sol;
  std::int64_t t = 0;
  for (auto _ : state) {
    const auto k = static_cast<std::size_t>(t++ % kClipFrames);
    if (state.range(0) == 0) {
      solver.solve(take.markers[k], valid, sol);
      benchmark::DoNotOptimize(sol.positions.data());
    } else {
      poser.solve(take.markers[k], valid, sols[k], pose);
      benchmark::DoNotOptimize(pose.data());
    }
  }
  state.SetLabel(state.range(0) == 0 ? "MarkerSolver" : "MarkerPoseSolver");
}
BENCHMARK(BM_PoseSolveSteps)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_PosePathSkeletal(benchmark::State& state) {
  static const MarkerTake take;
  stretch::SkeletalStylizer stylizer(take.rest, kRate);
  stretch::StylizedFrame out;
  std::int64_t t = 0;
  for (auto _ : state) {
    const auto& p = take.poses[static_cast<std::size_t>(t % kClipFrames)];
    benchmark::DoNotOptimize(stylizer.push(p, t++, out));
  }
}
BENCHMARK(BM_PosePathSkeletal)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
