// Mesh helpers of core/surface/mesh.hpp: closure and winding (the renderers' back-face culling).
#include "core/surface/mesh.hpp"

#include <gtest/gtest.h>

#include "core/surface/mesh_io.hpp"
#include "sim/performer/performer.hpp"
#include "tests/render/test_meshes.hpp"
#include "tests/support/test_data.hpp"

namespace ts = toonstage::surface;
using toonstage::test::unit_cube;

TEST(MeshClosure, ClosedMeshesAndTheirWinding) {
  auto m = unit_cube();
  EXPECT_EQ(ts::closure(m.V, m.F), ts::Closure::kOutward);
  m.F.col(1).swap(m.F.col(2));
  EXPECT_EQ(ts::closure(m.V, m.F), ts::Closure::kInward);
  const auto performer = toonstage::sim::make_performer();
  EXPECT_EQ(ts::closure(performer.mesh.V, performer.mesh.F), ts::Closure::kOutward);
}

TEST(MeshClosure, OpenNonManifoldAndMixedWindingAreOpen) {
  const auto m = unit_cube();
  EXPECT_EQ(ts::closure(m.V, m.F.topRows(11)), ts::Closure::kOpen);  // a hole
  Eigen::MatrixXi flipped = m.F;
  flipped.row(3) << flipped(3, 0), flipped(3, 2), flipped(3, 1);  // one face wound the other way
  EXPECT_EQ(ts::closure(m.V, flipped), ts::Closure::kOpen);
  Eigen::MatrixXi doubled(24, 3);
  doubled << m.F, m.F;  // every edge run twice the same way
  EXPECT_EQ(ts::closure(m.V, doubled), ts::Closure::kOpen);
  Eigen::MatrixXi bad = m.F;
  bad(0, 0) = 99;  // an index past #V
  EXPECT_EQ(ts::closure(m.V, bad), ts::Closure::kOpen);
  EXPECT_EQ(ts::closure(m.V, Eigen::MatrixXi()), ts::Closure::kOpen);
  const Eigen::MatrixXd flat = Eigen::MatrixXd::Zero(8, 3);  // closed but no volume
  EXPECT_EQ(ts::closure(flat, m.F), ts::Closure::kOpen);
}

// The MakeHuman base mesh has open boundaries (eyes, mouth, separate shells): drawn two-sided.
TEST(MeshClosure, MakeHumanBaseMeshIsOpen) {
  const auto file = toonstage::test::shared_data_file("mesh/makehuman_base.obj");
  if (!file) GTEST_SKIP() << toonstage::test::skip_reason();
  const auto mesh = ts::read_mesh(*file);
  EXPECT_EQ(ts::closure(mesh.V, mesh.F), ts::Closure::kOpen);
}
