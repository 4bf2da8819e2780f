// Surface benchmarks (docs/performance.md, "Surface"):
//  - per-frame cage fit + LoG filter + rebuild at ~20k vertices / ~116 handles, sparse W (k kept
//    per vertex) against a dense-W baseline in the same binary;
//  - harmonic-coordinates precompute at 64 cells on the humanoid cage, and on a ~130-handle box
//    cage over a cube (a 69^3 grid, the worst case for fill-in), direct and multigrid side by
//    side;
//  - mean value coordinates per vertex; skinning per frame.
#include <benchmark/benchmark.h>

#include "core/surface/cage.hpp"
#include "core/surface/cage_filter.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mean_value_coordinates.hpp"
#include "core/surface/skinning.hpp"
#include "sim/performer/performer.hpp"

#include <Eigen/Cholesky>

#include <cstdlib>
#include <random>
#include <string>

using namespace toonstage;

namespace {

struct Scene {
  sim::Performer performer;
  surface::TriMesh cage;
  Eigen::MatrixXd hc;                  // dense harmonic coordinates, #V by #handles
  std::vector<Eigen::MatrixXd> poses;  // skinned frames of the procedural clip
};

const Scene& scene() {
  static const Scene s = [] {
    Scene r;
    sim::PerformerOptions o;
    o.target_vertices = 20000;
    r.performer = sim::make_performer(o);
    r.cage = surface::make_humanoid_cage(r.performer.mesh, r.performer.skeleton);
    r.hc = surface::harmonic_coordinates(r.cage, r.performer.mesh.V, {});
    const auto clip = sim::performer_motion(1.0, 120.0);
    surface::Skinner skin(r.performer.skeleton, r.performer.mesh.V, r.performer.weights);
    for (int t = 0; t < clip.frame_count(); t += 4) {
      skin.pose_from_frame(clip.frame(t));
      Eigen::MatrixXd V;
      skin.skin(V);
      r.poses.push_back(V);
    }
    return r;
  }();
  return s;
}

void BM_CageFrameSparse(benchmark::State& state) {
  const auto& s = scene();
  const int k = static_cast<int>(state.range(0));
  const surface::CageWeights W = surface::reduce_weights(s.hc, k);
  surface::CageFilterParams p;
  surface::CageFilter f(W, s.cage.V, 120.0, p);
  Eigen::MatrixXd out(s.performer.mesh.V.rows(), 3);
  std::size_t t = 0;
  for (auto _ : state) {
    f.push(s.poses[t++ % s.poses.size()], out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["vertices"] = static_cast<double>(W.rows());
  state.counters["handles"] = static_cast<double>(W.cols());
  state.counters["lookahead"] = f.lookahead_frames();
}
BENCHMARK(BM_CageFrameSparse)->Arg(8)->Arg(16)->Unit(benchmark::kMicrosecond);

// Baseline: the same frame with the dense W (every handle weighs on every vertex).
void BM_CageFrameDense(benchmark::State& state) {
  const auto& s = scene();
  const Eigen::MatrixXd& W = s.hc;
  const Eigen::Index m = W.cols();
  Eigen::MatrixXd A = W.transpose() * W;
  const double lambda = 1e-6 * A.diagonal().mean();
  A.diagonal().array() += lambda;
  const Eigen::LLT<Eigen::MatrixXd> llt(A);
  filter::StreamingCartoonFilter f(3 * static_cast<int>(m), 120.0, {});
  Eigen::MatrixXd c = s.cage.V, prev = s.cage.V, rhs(m, 3), filtered(m, 3), out(W.rows(), 3);
  std::vector<double> in(static_cast<std::size_t>(3 * m)), o(static_cast<std::size_t>(3 * m));
  std::size_t t = 0;
  for (auto _ : state) {
    const Eigen::MatrixXd& V = s.poses[t++ % s.poses.size()];
    rhs.noalias() = W.transpose() * V;
    c = rhs + lambda * prev;
    llt.solveInPlace(c);
    prev = c;
    for (Eigen::Index j = 0; j < m; ++j) {
      for (int a = 0; a < 3; ++a) in[static_cast<std::size_t>(3 * j + a)] = c(j, a);
    }
    if (f.push(in, o)) {
      for (Eigen::Index j = 0; j < m; ++j) {
        for (int a = 0; a < 3; ++a) filtered(j, a) = o[static_cast<std::size_t>(3 * j + a)];
      }
      out.noalias() = W * filtered;
    }
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_CageFrameDense)->Unit(benchmark::kMicrosecond);

// Arg: 0 = direct (CHOLMOD), 1 = multigrid-preconditioned CG; rows side by side.
surface::HarmonicSolver solver_arg(std::int64_t a) {
  return a ? surface::HarmonicSolver::kMultigrid : surface::HarmonicSolver::kDirect;
}

void report(benchmark::State& state, const surface::HarmonicReport& rep, int handles) {
  state.counters["unknowns"] = rep.unknowns;
  state.counters["handles"] = handles;
  state.counters["factor_s"] = rep.factor_seconds;  // multigrid: its setup
  state.counters["solve_s"] = rep.solve_seconds;
  state.counters["iterations"] = rep.iterations;
  state.counters["residual"] = rep.residual;
  state.SetLabel(rep.solver);
}

void BM_HarmonicCoordinatesHumanoid64(benchmark::State& state) {
  const auto& s = scene();
  surface::HarmonicReport rep;
  surface::HarmonicOptions o;
  o.solver = solver_arg(state.range(0));
  o.threads = 1;  // one core, as the direct solver
  for (auto _ : state) {
    auto W = surface::harmonic_coordinates(s.cage, s.performer.mesh.V, o, &rep);
    benchmark::DoNotOptimize(W.data());
  }
  report(state, rep, s.cage.vertex_count());
}
BENCHMARK(BM_HarmonicCoordinatesHumanoid64)
    ->Arg(0)
    ->Arg(1)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// Args: resolution, solver (0 direct, 1 multigrid), threads (multigrid).
void BM_HarmonicCoordinatesCube(benchmark::State& state) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixXd P(20000, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) P.row(i) << u(rng), u(rng), u(rng);
  const auto cage = surface::make_box_cage(P, 0.02, {5, 5, 4});  // 132 handles
  surface::HarmonicReport rep;
  surface::HarmonicOptions o;
  o.resolution = static_cast<int>(state.range(0));
  o.solver = solver_arg(state.range(1));
  o.threads = static_cast<int>(state.range(2));
  for (auto _ : state) {
    auto W = surface::harmonic_coordinates(cage, P, o, &rep);
    benchmark::DoNotOptimize(W.data());
  }
  report(state, rep, cage.vertex_count());
}
// The direct solver on the full 69^3 grid (258k unknowns) takes minutes and 1.6 GB, so it only
// runs with TOONSTAGE_BENCH_HEAVY=1 (docs/performance.md).
const bool kHeavy = [] {
  const char* e = std::getenv("TOONSTAGE_BENCH_HEAVY");
  if (e && std::string(e) == "1") {
    benchmark::RegisterBenchmark("BM_HarmonicCoordinatesCube/64/0/1", BM_HarmonicCoordinatesCube)
        ->Args({64, 0, 1})
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
  }
  return true;
}();
BENCHMARK(BM_HarmonicCoordinatesCube)
    ->Args({32, 0, 1})
    ->Args({32, 1, 1})
    ->Args({64, 1, 1})
    ->Args({64, 1, 2})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

void BM_MeanValueCoordinatesPerVertex(benchmark::State& state) {
  const auto& s = scene();
  Eigen::MatrixX3d u;
  Eigen::VectorXd d, w(s.cage.vertex_count());
  Eigen::Index i = 0;
  for (auto _ : state) {
    surface::mean_value_coordinates(s.cage, s.performer.mesh.V.row(i).transpose(), w, u, d);
    i = (i + 1) % s.performer.mesh.V.rows();
    benchmark::DoNotOptimize(w.data());
  }
  state.counters["handles"] = s.cage.vertex_count();
}
BENCHMARK(BM_MeanValueCoordinatesPerVertex)->Unit(benchmark::kMicrosecond);

void BM_SkinPerFrame(benchmark::State& state) {
  const auto& s = scene();
  surface::SkinningOptions o;
  o.method =
      state.range(0) ? surface::SkinningMethod::kDualQuaternion : surface::SkinningMethod::kLinear;
  surface::Skinner skin(s.performer.skeleton, s.performer.mesh.V, s.performer.weights, o);
  const auto clip = sim::performer_motion(1.0, 120.0);
  Eigen::MatrixXd V(s.performer.mesh.V.rows(), 3);
  int t = 0;
  for (auto _ : state) {
    skin.pose_from_frame(clip.frame(t++ % clip.frame_count()));
    skin.skin(V);
    benchmark::DoNotOptimize(V.data());
  }
  state.SetLabel(state.range(0) ? "dqs" : "lbs");
}
BENCHMARK(BM_SkinPerFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
