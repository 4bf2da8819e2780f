#include "core/surface/cage.hpp"

#include "sim/performer/performer.hpp"

#include <gtest/gtest.h>

#include <numbers>

using namespace toonstage;

namespace {

const sim::Performer& performer() {
  static const sim::Performer p = [] {
    sim::PerformerOptions o;
    o.target_vertices = 2500;
    return sim::make_performer(o);
  }();
  return p;
}

}  // namespace

TEST(WindingNumber, InsideOneOutsideZero) {
  Eigen::MatrixXd V(1, 3);
  V << 0, 0, 0;
  const auto box = surface::make_box_cage(V, 1.0, {2, 3, 1});
  EXPECT_NEAR(surface::winding_number(box.V, box.F, {0.1, 0.2, -0.3}), 1.0, 1e-9);
  EXPECT_NEAR(surface::winding_number(box.V, box.F, {3, 0, 0}), 0.0, 1e-9);
  const auto r = surface::check_cage(box, V, 0.5);
  EXPECT_TRUE(r.ok()) << r.summary();
  EXPECT_NEAR(r.volume, 8.0, 1e-9);
  // Surface lattice points of a 2 x 3 x 1 box: all (3*4*2) minus the interior (none here).
  EXPECT_EQ(box.vertex_count(), 24);
}

TEST(ClosestPoint, BarycentricsReproduceThePoint) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Eigen::Vector3d bary;
  const auto q = surface::closest_point_on_triangle({0.2, 0.3, 0.5}, a, b, c, &bary);
  EXPECT_LT((q - Eigen::Vector3d(0.2, 0.3, 0)).norm(), 1e-12);
  EXPECT_LT((bary - Eigen::Vector3d(0.5, 0.2, 0.3)).norm(), 1e-12);
  const auto e = surface::closest_point_on_triangle({2, -1, 0}, a, b, c, &bary);
  EXPECT_LT((e - b).norm(), 1e-12);
}

TEST(CheckCage, ReportsPointsOutsideAndOpenCages) {
  Eigen::MatrixXd V(2, 3);
  V << 0, 0, 0, 1, 1, 1;
  auto box = surface::make_box_cage(V, 0.1, {1, 1, 1});
  Eigen::MatrixXd pts(3, 3);
  pts << 0.5, 0.5, 0.5, 5, 0, 0, 1.05, 0.5, 0.5;
  auto r = surface::check_cage(box, pts, 0.0);
  EXPECT_EQ(r.outside, std::vector<int>({1}));
  r = surface::check_cage(box, pts, 0.08);
  EXPECT_EQ(r.outside, std::vector<int>({1, 2}));
  box.F.conservativeResize(box.F.rows() - 1, 3);
  r = surface::check_cage(box, pts.topRows(1), 0.0);
  EXPECT_GT(r.boundary_edges, 0);
  EXPECT_FALSE(r.ok());
  EXPECT_THROW(surface::orient_outward(box), std::invalid_argument);
}

TEST(HumanoidCage, EnclosesThePerformerWithAboutAHundredHandles) {
  const auto& p = performer();
  const auto cage = surface::make_humanoid_cage(p.mesh, p.skeleton);
  const auto r = surface::check_cage(cage, p.mesh.V, 0.5e-3);
  EXPECT_TRUE(r.ok()) << r.summary();
  EXPECT_GE(cage.vertex_count(), 90);
  EXPECT_LE(cage.vertex_count(), 140);
  // A fitted cage, not a box: much smaller than the bounding box.
  const auto b = surface::bounds(p.mesh.V);
  const double box_volume = (b.row(1) - b.row(0)).prod();
  EXPECT_LT(r.volume, 0.5 * box_volume);
}

TEST(HumanoidCage, NeedsCmuJointNames) {
  const auto& p = performer();
  motion::Skeleton s;
  s.add_joint("root", -1, {0, 0, 0});
  EXPECT_THROW(surface::make_humanoid_cage(p.mesh, s), std::invalid_argument);
}

// Regression: on coarse meshes every foot vertex can be nearest to the shin; the foot box must
// still be sized from them.
TEST(HumanoidCage, EnclosesCoarsePerformers) {
  for (int n : {800, 1200}) {
    sim::PerformerOptions o;
    o.target_vertices = n;
    const auto p = sim::make_performer(o);
    const auto cage = surface::make_humanoid_cage(p.mesh, p.skeleton);
    const auto r = surface::check_cage(cage, p.mesh.V, 0.5e-3);
    EXPECT_TRUE(r.ok()) << n << ": " << r.summary();
    EXPECT_TRUE(cage.V.allFinite());
    EXPECT_LT(cage.V.cwiseAbs().maxCoeff(), 3.0) << "no runaway cage vertex";
  }
}
