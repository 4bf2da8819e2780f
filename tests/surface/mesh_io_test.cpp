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

namespace {

std::string base64(const std::vector<unsigned char>& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const unsigned v = (in[i] << 16) | ((i + 1 < in.size() ? in[i + 1] : 0) << 8) |
                       (i + 2 < in.size() ? in[i + 2] : 0);
    out += t[(v >> 18) & 63];
    out += t[(v >> 12) & 63];
    out += i + 1 < in.size() ? t[(v >> 6) & 63] : '=';
    out += i + 2 < in.size() ? t[v & 63] : '=';
  }
  return out;
}

template <typename T>
void append(std::vector<unsigned char>& b, std::initializer_list<T> values) {
  for (T v : values) {
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    b.insert(b.end(), p, p + sizeof(T));
  }
}

// A two-bone skinned strip (hip at the origin, knee 1 up) as a self-contained glTF 2.0 file.
std::string skinned_strip_gltf() {
  std::vector<unsigned char> b;
  append<float>(b, {0, 0, 0, 0.2f, 0, 0, 0, 1, 0, 0.2f, 1, 0, 0, 2, 0, 0.2f, 2, 0});  // 72
  append<std::uint16_t>(b, {0, 1, 3, 0, 3, 2, 2, 3, 5, 2, 5, 4});                     // 24
  append<std::uint8_t>(b, {0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0});
  append<float>(
      b, {1, 0, 0, 0, 1, 0, 0, 0, 0.5f, 0.5f, 0, 0, 0.5f, 0.5f, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0});
  append<float>(b, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1});
  append<float>(b, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -1, 0, 1});
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,2]}],
 "nodes":[{"name":"hip","children":[1]},{"name":"knee","translation":[0,1,0]},
          {"name":"strip","mesh":0,"skin":0}],
 "skins":[{"joints":[0,1],"inverseBindMatrices":4}],
 "meshes":[{"primitives":[{"attributes":{"POSITION":0,"JOINTS_0":2,"WEIGHTS_0":3},"indices":1}]}],
 "accessors":[
  {"bufferView":0,"componentType":5126,"count":6,"type":"VEC3","min":[0,0,0],"max":[0.2,2,0]},
  {"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"},
  {"bufferView":2,"componentType":5121,"count":6,"type":"VEC4"},
  {"bufferView":3,"componentType":5126,"count":6,"type":"VEC4"},
  {"bufferView":4,"componentType":5126,"count":2,"type":"MAT4"}],
 "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":72},{"buffer":0,"byteOffset":72,"byteLength":24},
  {"buffer":0,"byteOffset":96,"byteLength":24},{"buffer":0,"byteOffset":120,"byteLength":96},
  {"buffer":0,"byteOffset":216,"byteLength":128}],
 "buffers":[{"byteLength":344,"uri":"data:application/octet-stream;base64,)" +
         base64(b) + R"("}]})";
}

}  // namespace

TEST(MeshIo, ReadsARiggedGltfCharacter) {
  test::TempDir dir;
  write_text(dir.path() / "strip.gltf", skinned_strip_gltf());
  const auto c = surface::read_character(dir.path() / "strip.gltf");
  ASSERT_EQ(c.mesh.vertex_count(), 6);
  ASSERT_EQ(c.mesh.face_count(), 4);
  ASSERT_EQ(c.skeleton.size(), 2);
  EXPECT_EQ(c.skeleton.joint(0).name, "hip");
  EXPECT_EQ(c.skeleton.joint(1).name, "knee");
  EXPECT_LT((c.skeleton.joint(1).offset - Eigen::Vector3d(0, 1, 0)).norm(), 1e-6);
  ASSERT_TRUE(c.has_skin());
  surface::validate_weights(c.weights, 6, 2, 1e-6);
  for (int i = 0; i < 6; ++i) {
    const double y = c.mesh.V(i, 1);
    if (std::abs(y - 1) < 1e-6) {
      EXPECT_NEAR(c.weights.coeff(i, 1), 0.5, 1e-6);
    }
    if (y > 1.5) {
      EXPECT_NEAR(c.weights.coeff(i, 1), 1.0, 1e-6);
    }
    if (y < 0.5) {
      EXPECT_NEAR(c.weights.coeff(i, 0), 1.0, 1e-6);
    }
  }
}
