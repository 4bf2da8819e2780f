#include "core/surface/mesh_io.hpp"

#include "core/common/error.hpp"
#include "sim/performer/performer.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <fstream>

using namespace toonstage;

namespace {

const sim::Performer& performer() {
  static const sim::Performer p = [] {
    sim::PerformerOptions o;
    o.target_vertices = 1000;
    return sim::make_performer(o);
  }();
  return p;
}

void write_text(const std::filesystem::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

template <typename F>
std::string parse_error_of(F&& f) {
  try {
    f();
  } catch (const ParseError& e) {
    return e.what();
  }
  return "(no ParseError)";
}

}  // namespace

TEST(MeshIo, ObjRoundTripKeepsOrderAndAttributes) {
  test::TempDir dir;
  const auto& m = performer().mesh;
  surface::write_obj(dir.path() / "p.obj", m);
  const auto r = surface::read_mesh(dir.path() / "p.obj");
  ASSERT_EQ(r.V.rows(), m.V.rows());
  EXPECT_LT((r.V - m.V).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_EQ(r.F, m.F);
  ASSERT_EQ(r.C.rows(), m.C.rows());
  EXPECT_LT((r.C - m.C).cwiseAbs().maxCoeff(), 1e-4);
  ASSERT_EQ(r.UV.rows(), m.UV.rows());
  EXPECT_LT((r.UV - m.UV).cwiseAbs().maxCoeff(), 1e-7);
  ASSERT_EQ(r.N.rows(), m.N.rows());
}

TEST(MeshIo, PlyRoundTripKeepsOrderAndAttributes) {
  test::TempDir dir;
  const auto& m = performer().mesh;
  surface::write_ply(dir.path() / "p.ply", m);
  const auto r = surface::read_mesh(dir.path() / "p.ply");
  ASSERT_EQ(r.V.rows(), m.V.rows());
  EXPECT_LT((r.V - m.V).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(r.F, m.F);
  ASSERT_EQ(r.C.rows(), m.C.rows());
  EXPECT_LT((r.C - m.C).cwiseAbs().maxCoeff(), 0.01);  // 8-bit sRGB quantisation
  ASSERT_EQ(r.UV.rows(), m.UV.rows());
}

TEST(MeshIo, ReadsAsciiPlyAndObjPolygonsWithGroups) {
  test::TempDir dir;
  write_text(dir.path() / "q.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
             "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
             "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 255 255 255\n4 0 1 2 3\n");
  const auto q = surface::read_mesh(dir.path() / "q.ply");
  EXPECT_EQ(q.face_count(), 2);
  EXPECT_NEAR(q.C(0, 0), 1.0, 1e-6);
  EXPECT_NEAR(q.C(3, 2), 1.0, 1e-6);
  write_text(dir.path() / "g.obj",
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 5 5\ng a\nf 1 2 3 4\ng b\nf -3 -2 -1\n");
  const auto all = surface::read_mesh(dir.path() / "g.obj");
  EXPECT_EQ(all.vertex_count(), 5);
  EXPECT_EQ(all.face_count(), 3);
  surface::MeshReadOptions o;
  o.group = "a";
  const auto a = surface::read_mesh(dir.path() / "g.obj", o);
  EXPECT_EQ(a.vertex_count(), 4);
  EXPECT_EQ(a.face_count(), 2);
}

TEST(MeshIo, BadInputNamesFileAndLineOrByte) {
  test::TempDir dir;
  write_text(dir.path() / "bad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n");
  EXPECT_NE(parse_error_of([&] { surface::read_mesh(dir.path() / "bad.obj"); }).find("bad.obj:4:"),
            std::string::npos);
  write_text(dir.path() / "num.obj", "v 0 0 x\n");
  EXPECT_NE(parse_error_of([&] { surface::read_mesh(dir.path() / "num.obj"); }).find("num.obj:1:"),
            std::string::npos);
  // A binary PLY that claims a billion vertices: rejected before allocating.
  write_text(dir.path() / "huge.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
             "property float y\nproperty float z\nend_header\n\x01\x02");
  EXPECT_NE(
      parse_error_of([&] { surface::read_mesh(dir.path() / "huge.ply"); }).find("huge.ply:3:"),
      std::string::npos);
  // ... and one that claims more rows than its body holds.
  write_text(dir.path() / "short.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 1000000\nproperty float x\n"
             "property float y\nproperty float z\nend_header\n\x01\x02");
  EXPECT_NE(
      parse_error_of([&] { surface::read_mesh(dir.path() / "short.ply"); }).find("short.ply: byte"),
      std::string::npos);
  // Truncated binary body.
  surface::write_ply(dir.path() / "t.ply", performer().mesh);
  std::filesystem::resize_file(dir.path() / "t.ply",
                               std::filesystem::file_size(dir.path() / "t.ply") - 7);
  EXPECT_NE(parse_error_of([&] { surface::read_mesh(dir.path() / "t.ply"); }).find("t.ply: byte"),
            std::string::npos);
  write_text(dir.path() / "nomagic.ply", "plx\n");
  EXPECT_NE(parse_error_of([&] { surface::read_mesh(dir.path() / "nomagic.ply"); }).find(":1:"),
            std::string::npos);
  EXPECT_THROW(surface::read_mesh(dir.path() / "missing.obj"), Error);
}

TEST(MeshSequence, WritesNumberedFramesAndChecksConnectivity) {
  test::TempDir dir;
  const auto& m = performer().mesh;
  {
    surface::MeshSequenceWriter w(dir.path() / "seq", ".ply");
    for (int i = 0; i < 12; ++i) {
      surface::TriMesh f = m;
      f.V.col(1).array() += 0.01 * i;
      w.write(f);
    }
    EXPECT_EQ(w.frames_written(), 12);
  }
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "seq" / "frame_000011.ply"));
  surface::MeshSequenceReader r(dir.path() / "seq");
  ASSERT_EQ(r.frame_count(), 12);
  for (int i = 0; i < r.frame_count(); ++i) {
    const auto f = r.read(i);
    EXPECT_NEAR(f.V(0, 1), m.V(0, 1) + 0.01 * i, 1e-6);
  }
  // A frame with other faces is named in the error.
  surface::TriMesh bad = m;
  bad.F.conservativeResize(bad.F.rows() - 1, 3);
  surface::write_ply(dir.path() / "seq" / "frame_000012.ply", bad);
  surface::MeshSequenceReader r2(dir.path() / "seq");
  r2.read(0);
  EXPECT_NE(parse_error_of([&] { r2.read(12); }).find("frame_000012.ply"), std::string::npos);
  EXPECT_THROW(surface::MeshSequenceReader(dir.path() / "nothing"), Error);
}

TEST(MeshIo, AssimpReadsOtherFormats) {
  test::TempDir dir;
  write_text(dir.path() / "t.stl",
             "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
             "endloop\nendfacet\nendsolid t\n");
  const auto m = surface::read_mesh(dir.path() / "t.stl");
  EXPECT_EQ(m.face_count(), 1);
  EXPECT_EQ(m.vertex_count(), 3);
}

TEST(MeshIo, MakeHumanBodyGroup) {
  const auto file = test::shared_data_file("mesh/makehuman_base.obj");
  if (!file) GTEST_SKIP() << test::skip_reason();
  surface::MeshReadOptions o;
  o.group = "body";
  const auto m = surface::read_mesh(*file, o);
  EXPECT_EQ(m.vertex_count(), 13380);
  EXPECT_EQ(m.face_count(), 2 * 13378);
  ASSERT_EQ(m.UV.rows(), m.vertex_count());
}
