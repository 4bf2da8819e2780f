// Coordinate properties on an unseen real template: the MakeHuman base mesh (group `body`,
// 13 380 vertices, decimetres) inside a subdivided box cage.
#include "core/surface/cage.hpp"
#include "core/surface/cage_weights.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mean_value_coordinates.hpp"
#include "core/surface/mesh_io.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

using namespace toonstage;

namespace {

struct Real {
  surface::TriMesh mesh, cage;
};

std::optional<Real> makehuman() {
  const auto file = test::shared_data_file("mesh/makehuman_base.obj");
  if (!file) return std::nullopt;
  Real r;
  surface::MeshReadOptions o;
  o.group = "body";
  r.mesh = surface::read_mesh(*file, o);
  r.cage = surface::make_box_cage(r.mesh.V, 0.3, {3, 6, 2});
  return r;
}

}  // namespace

TEST(RealGeometry, MeanValueCoordinatesOnMakeHuman) {
  const auto r = makehuman();
  if (!r) GTEST_SKIP() << test::skip_reason();
  ASSERT_TRUE(surface::check_cage(r->cage, r->mesh.V).ok());
  const Eigen::MatrixXd W = surface::mean_value_coordinates(r->cage, r->mesh.V);
  const auto e = surface::coordinate_errors(W, r->cage, r->mesh.V);
  EXPECT_LT(e.partition_of_unity, 1e-6);
  EXPECT_LT(e.linear_precision, 1e-9);
  EXPECT_GE(e.min_weight, -1e-9) << "a box is convex: MVC are non-negative inside it";
}

TEST(RealGeometry, HarmonicCoordinatesOnMakeHuman) {
  const auto r = makehuman();
  if (!r) GTEST_SKIP() << test::skip_reason();
  surface::HarmonicOptions o;
  o.resolution = 24;
  surface::HarmonicReport rep;
  const Eigen::MatrixXd W = surface::harmonic_coordinates(r->cage, r->mesh.V, o, &rep);
  const auto e = surface::coordinate_errors(W, r->cage, r->mesh.V);
  EXPECT_LT(e.partition_of_unity, 1e-6);
  EXPECT_GE(e.min_weight, -1e-12);
  EXPECT_LT(e.linear_precision, rep.spacing) << "within the grid error (one cell)";
  // Boundary interpolation: points on the cage's faces get (close to) the face's barycentrics.
  Eigen::MatrixXd P(2, 3);
  for (int r2 = 0; r2 < 2; ++r2) {
    const int f = 7 + 40 * r2;
    P.row(r2) = (r->cage.V.row(r->cage.F(f, 0)) + r->cage.V.row(r->cage.F(f, 1)) +
                 r->cage.V.row(r->cage.F(f, 2))) /
                3.0;
  }
  const Eigen::MatrixXd B = surface::harmonic_coordinates(r->cage, P, o);
  for (int r2 = 0; r2 < 2; ++r2) {
    const int f = 7 + 40 * r2;
    double own = 0;
    for (int k = 0; k < 3; ++k) own += B(r2, r->cage.F(f, k));
    EXPECT_GT(own, 0.7);
  }
}
