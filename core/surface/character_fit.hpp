#pragma once
// A character from a file, ready to be driven by the pose skeleton (paper Fig. 4: a template
// skin driven by the stretched skeleton). One implementation for the daemon's `character:`
// section and the CLI's `skin` / `render`.
//
// Any mesh Assimp opens (glTF 2.0, FBX, Collada, ...) or our OBJ/PLY readers:
// - a file with a skin keeps its weights and bind pose; the mesh and the rig are only turned to
//   Y up and scaled to metres (to the pose skeleton's height unless `scale` is given);
// - a bare mesh is fitted to the pose skeleton's rest pose: Y up, facing +Z, scaled to the
//   skeleton's height, feet on its lowest joint; the rig is the pose skeleton with its arm and
//   leg chains turned (in the frontal plane) and scaled onto the mesh's limbs (an A-pose mesh on
//   a T-pose skeleton), then bound with heat weights (heat_weights.hpp).
// The result is in metres, Y up, facing +Z, left = +X: the frame of the pose path.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/motion/skeleton.hpp"
#include "core/surface/heat_weights.hpp"
#include "core/surface/joint_map.hpp"
#include "core/surface/mesh_io.hpp"
#include "core/surface/retarget.hpp"

namespace toonstage::surface {

struct CharacterFitOptions {
  // File units -> metres; 0: the pose skeleton's rest height over the mesh's height.
  double scale = 0.0;
  // The file's up axis: auto (Z when the mesh is clearly tallest along Z, else Y), y, z, -y, -z,
  // x, -x.
  std::string up_axis = "auto";
  // Where the character faces once upright: auto (a bare mesh: where its feet point; a rigged
  // file: +z, glTF's and Mixamo's convention), +z, -z, +x, -x.
  std::string facing = "auto";
  // OBJ: only this group's faces ("body" for the MakeHuman base mesh, whose helpers and joint
  // cubes are other groups). Empty: all.
  std::string group;
  HeatWeightOptions heat;
  // Heat weights are cached here, keyed by a hash of their inputs; empty: computed every time.
  std::filesystem::path cache_dir;
};

struct FittedCharacter {
  Character character;  // metres, Y up, facing +Z; weights #V by rig joints
  bool skin_from_file = false;
  bool weights_from_cache = false;
  double scale = 1.0;  // applied (file units -> metres)
  // The whole fit: x_fitted = scale * rotation * x_file + translation (for a cage or props
  // modelled in the character file's frame).
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  std::string up_axis, facing;  // what auto resolved to
  double read_seconds = 0, fit_seconds = 0, bind_seconds = 0;
};

// Progress of the slow part (the heat weights): 0..1 and what runs.
using FitProgress = std::function<void(double fraction, const std::string& what)>;

// `pose_skeleton` in its own units, `metres_per_unit` of them. Throws ParseError naming the file
// (no triangles, a skin that references missing bones, an unreadable file, ...) or
// std::invalid_argument (bad options).
FittedCharacter fit_character(const std::filesystem::path& file,
                              const motion::Skeleton& pose_skeleton, double metres_per_unit,
                              const CharacterFitOptions& options = {},
                              const FitProgress& progress = {});

// A mesh in the character file's frame (a cage modelled around it) moved as the character was.
TriMesh to_fitted_frame(TriMesh mesh, const FittedCharacter& fit);

// The cache key of a heat-weight binding: FNV-1a 64 of the mesh, the rig's rest pose and
// hierarchy, and the options, as 16 hex digits.
std::string heat_weights_key(const TriMesh& mesh, const motion::Skeleton& rig,
                             const HeatWeightOptions& options);
// heat_weights() through a cache folder (created). A damaged or mismatched file is recomputed.
SkinWeights heat_weights_cached(const TriMesh& mesh, const motion::Skeleton& rig,
                                const HeatWeightOptions& options,
                                const std::filesystem::path& cache_dir, bool* from_cache = nullptr);

// A skeletal clip's units: a rest pose spanning more than 5 units is not in metres, and then
// the CMU cgspeed conversion's unit is by far the likeliest (bvh-playback's rule).
double guess_metres_per_unit(const motion::Skeleton& skeleton);

// A clip re-expressed on the character's rig through the joint map: the clip's joints take the
// rig names they drive (joint_map.hpp), then retarget() by name. `binding` (optional) says what
// was mapped. Throws ParseError naming the map's file for a bad map.
motion::MotionClip clip_on_character(const motion::MotionClip& clip, const motion::Skeleton& rig,
                                     const JointMap& map, const RetargetOptions& options = {},
                                     RetargetReport* report = nullptr,
                                     JointBinding* binding = nullptr,
                                     const std::string& rig_source = "the character");

}  // namespace toonstage::surface
