#include "core/surface/cage.hpp"
#include "core/surface/cage_weights.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mean_value_coordinates.hpp"

#include "sim/performer/performer.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <random>

using namespace toonstage;

namespace {

struct Scene {
  sim::Performer performer;
  surface::TriMesh cage;
};

const Scene& scene() {
  static const Scene s = [] {
    Scene r;
    sim::PerformerOptions o;
    o.target_vertices = 1500;
    r.performer = sim::make_performer(o);
    r.cage = surface::make_humanoid_cage(r.performer.mesh, r.performer.skeleton);
    return r;
  }();
  return s;
}

}  // namespace

TEST(MeanValueCoordinates, PartitionOfUnityAndLinearPrecisionOnThePerformer) {
  const auto& s = scene();
  const Eigen::MatrixXd W = surface::mean_value_coordinates(s.cage, s.performer.mesh.V);
  const auto e = surface::coordinate_errors(W, s.cage, s.performer.mesh.V);
  EXPECT_LT(e.partition_of_unity, 1e-6);
  EXPECT_LT(e.linear_precision, 1e-9);
}

TEST(MeanValueCoordinates, InterpolateOnTheCage) {
  const auto& s = scene();
  // At a cage vertex: its indicator. On a face: the face's barycentric coordinates.
  Eigen::MatrixXd P(2, 3);
  P.row(0) = s.cage.V.row(5);
  const Eigen::Vector3d a = s.cage.V.row(s.cage.F(3, 0)), b = s.cage.V.row(s.cage.F(3, 1)),
                        c = s.cage.V.row(s.cage.F(3, 2));
  P.row(1) = (0.2 * a + 0.3 * b + 0.5 * c).transpose();
  const Eigen::MatrixXd W = surface::mean_value_coordinates(s.cage, P);
  EXPECT_NEAR(W(0, 5), 1.0, 1e-12);
  EXPECT_NEAR(W.row(0).sum(), 1.0, 1e-12);
  EXPECT_NEAR(W(1, s.cage.F(3, 0)), 0.2, 1e-6);
  EXPECT_NEAR(W(1, s.cage.F(3, 1)), 0.3, 1e-6);
  EXPECT_NEAR(W(1, s.cage.F(3, 2)), 0.5, 1e-6);
}

// Every property check runs on both solvers.
class HarmonicSolvers : public ::testing::TestWithParam<surface::HarmonicSolver> {
 protected:
  surface::HarmonicOptions options(int resolution) const {
    surface::HarmonicOptions o;
    o.resolution = resolution;
    o.solver = GetParam();
    return o;
  }
};

TEST_P(HarmonicSolvers, PropertiesOnThePerformer) {
  const auto& s = scene();
  surface::HarmonicReport rep;
  const Eigen::MatrixXd W =
      surface::harmonic_coordinates(s.cage, s.performer.mesh.V, options(40), &rep);
  ASSERT_GT(rep.unknowns, 1000);
  EXPECT_STREQ(rep.solver, GetParam() == surface::HarmonicSolver::kDirect ? "direct" : "multigrid");
  const auto e = surface::coordinate_errors(W, s.cage, s.performer.mesh.V);
  EXPECT_LT(e.partition_of_unity, 1e-6);
  EXPECT_GE(e.min_weight, -1e-12) << "harmonic coordinates are non-negative";
  // Linear precision up to the grid error (first order in the spacing).
  EXPECT_LT(e.linear_precision, 1.0 * rep.spacing) << "spacing " << rep.spacing;
  // Locality: a vertex of the left hand barely feels the right foot's handles.
  const auto red = surface::reduce_weights(W, 12);
  const auto er = surface::coordinate_errors(red, s.cage, s.performer.mesh.V);
  EXPECT_LT(er.partition_of_unity, 1e-12);
  EXPECT_LE(er.mean_nonzeros, 12.0);
}

// A box cage around a filled cube: the interior is most of the grid (the multigrid's case).
TEST_P(HarmonicSolvers, PropertiesOnABoxCage) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixXd P(500, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) P.row(i) << u(rng), u(rng), u(rng);
  const auto cage = surface::make_box_cage(P, 0.02, {3, 3, 2});
  surface::HarmonicReport rep;
  const Eigen::MatrixXd W = surface::harmonic_coordinates(cage, P, options(24), &rep);
  ASSERT_GT(rep.unknowns, 10000);
  const auto e = surface::coordinate_errors(W, cage, P);
  EXPECT_LT(e.partition_of_unity, 1e-6);
  EXPECT_GE(e.min_weight, -1e-12);
  EXPECT_LT(e.linear_precision, 1.0 * rep.spacing) << "spacing " << rep.spacing;
  if (GetParam() == surface::HarmonicSolver::kMultigrid) {
    EXPECT_GT(rep.levels, 1);
    EXPECT_LE(rep.residual, 1e-8);
    EXPECT_LT(rep.iterations, 30);
  }
}

TEST_P(HarmonicSolvers, InterpolateOnTheCageBoundary) {
  const auto& s = scene();
  // Points on cage faces (slightly inside): the weights approach the face's barycentrics.
  Eigen::MatrixXd P(4, 3);
  std::vector<Eigen::Vector3d> bary = {
      {0.2, 0.3, 0.5}, {0.6, 0.2, 0.2}, {0.34, 0.33, 0.33}, {0.1, 0.8, 0.1}};
  const int faces[4] = {0, 40, 80, 120};
  for (int r = 0; r < 4; ++r) {
    const int f = faces[r];
    P.row(r).setZero();
    for (int k = 0; k < 3; ++k) P.row(r) += bary[r][k] * s.cage.V.row(s.cage.F(f, k));
  }
  surface::HarmonicReport rep;
  const Eigen::MatrixXd W = surface::harmonic_coordinates(s.cage, P, options(48), &rep);
  for (int r = 0; r < 4; ++r) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(W(r, s.cage.F(faces[r], k)), bary[r][k], 0.2) << "point " << r;
    }
    // Most of the weight is on the face's own three handles.
    double own = 0;
    for (int k = 0; k < 3; ++k) own += W(r, s.cage.F(faces[r], k));
    EXPECT_GT(own, 0.7) << "point " << r;
  }
}

INSTANTIATE_TEST_SUITE_P(DirectAndMultigrid, HarmonicSolvers,
                         ::testing::Values(surface::HarmonicSolver::kDirect,
                                           surface::HarmonicSolver::kMultigrid),
                         [](const auto& info) {
                           return info.param == surface::HarmonicSolver::kDirect ? "Direct"
                                                                                 : "Multigrid";
                         });

TEST(HarmonicCoordinates, BothSolversAgreeOnASmallCage) {
  const auto& s = scene();
  surface::HarmonicOptions o;
  o.resolution = 32;
  o.solver = surface::HarmonicSolver::kDirect;
  surface::HarmonicReport rd, rm;
  const Eigen::MatrixXd Wd = surface::harmonic_coordinates(s.cage, s.performer.mesh.V, o, &rd);
  o.solver = surface::HarmonicSolver::kMultigrid;
  const Eigen::MatrixXd Wm = surface::harmonic_coordinates(s.cage, s.performer.mesh.V, o, &rm);
  EXPECT_EQ(rd.unknowns, rm.unknowns);
  EXPECT_LT((Wd - Wm).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(HarmonicCoordinates, AutoSolverSwitchesAtTheThreshold) {
  const auto& s = scene();
  surface::HarmonicOptions o;
  o.resolution = 32;
  surface::HarmonicReport rep;
  o.direct_max_unknowns = 1 << 30;
  surface::harmonic_coordinates(s.cage, s.performer.mesh.V.topRows(10), o, &rep);
  EXPECT_STREQ(rep.solver, "direct");
  o.direct_max_unknowns = rep.unknowns - 1;
  surface::harmonic_coordinates(s.cage, s.performer.mesh.V.topRows(10), o, &rep);
  EXPECT_STREQ(rep.solver, "multigrid");
}

TEST(HarmonicCoordinates, CacheRoundTripsAndIgnoresCorruptFiles) {
  const auto& s = scene();
  surface::HarmonicOptions o;
  o.resolution = 16;
  test::TempDir dir("hc-cache");
  surface::HarmonicReport r1, r2;
  const auto W1 =
      surface::harmonic_coordinates_cached(s.cage, s.performer.mesh.V, dir.path(), o, &r1);
  EXPECT_FALSE(r1.from_cache);
  const auto W2 =
      surface::harmonic_coordinates_cached(s.cage, s.performer.mesh.V, dir.path(), o, &r2);
  EXPECT_TRUE(r2.from_cache);
  EXPECT_EQ(W1, W2);
  // Another resolution is another key.
  EXPECT_NE(surface::harmonic_cache_key(s.cage, s.performer.mesh.V, o),
            surface::harmonic_cache_key(s.cage, s.performer.mesh.V, {}));
  // Corrupt the file: it is recomputed, not trusted.
  const auto file =
      dir.path() / ("hc-" + surface::harmonic_cache_key(s.cage, s.performer.mesh.V, o) + ".bin");
  ASSERT_TRUE(std::filesystem::exists(file));
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(0);
    f.write("XXXX", 4);
  }
  surface::HarmonicReport r3;
  const auto W3 =
      surface::harmonic_coordinates_cached(s.cage, s.performer.mesh.V, dir.path(), o, &r3);
  EXPECT_FALSE(r3.from_cache);
  EXPECT_EQ(W1, W3);
  std::filesystem::resize_file(file, 100);
  surface::HarmonicReport r4;
  surface::harmonic_coordinates_cached(s.cage, s.performer.mesh.V, dir.path(), o, &r4);
  EXPECT_FALSE(r4.from_cache);
}

TEST(HarmonicCoordinates, RejectsBadOptions) {
  const auto& s = scene();
  surface::HarmonicOptions o;
  o.resolution = 2;
  EXPECT_THROW(surface::harmonic_coordinates(s.cage, s.performer.mesh.V, o), std::invalid_argument);
}

TEST(ReduceWeights, KeepsTheStrongestAndRenormalises) {
  Eigen::MatrixXd W(2, 4);
  W << 0.1, 0.5, 0.3, 0.1, 0.0, 0.0, 1.0, 0.0;
  const auto R = surface::reduce_weights(W, 2);
  EXPECT_NEAR(R.coeff(0, 1), 0.5 / 0.8, 1e-12);
  EXPECT_NEAR(R.coeff(0, 2), 0.3 / 0.8, 1e-12);
  EXPECT_EQ(R.row(0).nonZeros(), 2);
  EXPECT_EQ(R.row(1).nonZeros(), 1);
  const auto T = surface::reduce_weights(W, 0, 0.2);
  EXPECT_EQ(T.row(0).nonZeros(), 2);
}
