#pragma once
// Mesh and character files.
//
// OBJ and PLY are read by our own parsers, which keep the file's vertex order (so frames of a
// sequence correspond vertex by vertex) and report errors as ParseError with the line (OBJ, ASCII
// PLY) or byte offset (binary PLY). Other formats (glTF 2.0 .gltf/.glb, FBX, ...) go through
// Assimp, which also provides rigged characters (skeleton + skin weights).
//
// Colours: files carry 8-bit or [0,1] sRGB-encoded colours; TriMesh::C is linear RGB, so readers
// decode and writers encode the sRGB transfer curve.
#include "core/motion/skeleton.hpp"
#include "core/surface/mesh.hpp"
#include "core/surface/skinning.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace toonstage::surface {

struct MeshReadOptions {
  // OBJ: keep only faces of this group ("g NAME" or "o NAME"), and only the vertices they use.
  // Empty: every face, every vertex in file order.
  std::string group;
  // Refuse files with more vertices or faces than this (a corrupt count must not allocate).
  std::int64_t max_elements = 50'000'000;
};

// Reads by extension: .obj, .ply with our parsers, anything else through Assimp. Polygons are
// fan-triangulated. Throws ParseError (bad content) or toonstage::Error (unreadable file).
TriMesh read_mesh(const std::filesystem::path& path, const MeshReadOptions& options = {});
TriMesh read_obj(const std::filesystem::path& path, const MeshReadOptions& options = {});
TriMesh read_ply(const std::filesystem::path& path, const MeshReadOptions& options = {});

// Writers (ASCII OBJ with "v x y z r g b" colours when C is set; binary little-endian PLY with
// float positions, normals, s/t texture coordinates and uchar colours). By extension.
void write_mesh(const std::filesystem::path& path, const TriMesh& mesh);
void write_obj(const std::filesystem::path& path, const TriMesh& mesh);
void write_ply(const std::filesystem::path& path, const TriMesh& mesh);

// Numbered frames: DIR/PREFIX_000042.EXT (6 digits).
std::filesystem::path sequence_frame_path(const std::filesystem::path& dir, int index,
                                          const std::string& extension = ".ply",
                                          const std::string& prefix = "frame");

class MeshSequenceWriter {
 public:
  // Creates `dir` when missing. extension: ".obj" or ".ply".
  explicit MeshSequenceWriter(std::filesystem::path dir, std::string extension = ".ply",
                              std::string prefix = "frame");
  void write(const TriMesh& mesh);  // the next frame
  int frames_written() const { return next_; }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  std::string extension_, prefix_;
  int next_ = 0;
};

// A folder of OBJ/PLY frames with identical connectivity (dense surface capture playback), in
// natural name order (frame_2 before frame_10).
class MeshSequenceReader {
 public:
  // Throws toonstage::Error when the folder is missing or holds no OBJ/PLY file.
  explicit MeshSequenceReader(const std::filesystem::path& dir, MeshReadOptions options = {});
  int frame_count() const { return static_cast<int>(files_.size()); }
  const std::filesystem::path& frame_path(int i) const {
    return files_[static_cast<std::size_t>(i)];
  }
  // Reads frame i. Every frame must have frame 0's vertex count and faces; a mismatch throws
  // ParseError naming the frame file.
  TriMesh read(int i);

 private:
  std::vector<std::filesystem::path> files_;
  MeshReadOptions options_;
  Eigen::MatrixXi faces_;
  Eigen::Index vertices_ = -1;
};

// A rigged character: bind-pose mesh, a skeleton whose rest pose is the bind pose (joint frames
// aligned with the world, as in BVH; offsets from the bind positions of the bones), and skin
// weights (#V by #joints). Read through Assimp (glTF 2.0, FBX, COLLADA ...). A file with bones
// but no vertex weights gets heat-diffusion weights (heat_weights.hpp).
struct Character {
  TriMesh mesh;
  motion::Skeleton skeleton;
  SkinWeights weights;  // empty when the file has no skin
  bool has_skin() const { return weights.rows() > 0; }
};
Character read_character(const std::filesystem::path& path);

// sRGB transfer curve.
float srgb_to_linear(float c);
float linear_to_srgb(float c);

}  // namespace toonstage::surface
