// toonstage skin CHARACTER MOTION.bvh -o OUTDIR: a mesh sequence from a skeletal clip (Fig. 4).
//   CHARACTER: the word `performer` (the built-in procedural performer, see sim/performer) or a
//              mesh file (glTF 2.0 .gltf/.glb, FBX, Collada, OBJ, PLY, ...): a rigged file keeps
//              its skin, a bare mesh is fitted to the clip's rest pose and bound with heat
//              weights (core/surface/character_fit.hpp, the daemon's `character:` does the same).
//   The clip's joints are mapped onto the rig (--joint-map: a YAML file, or auto/cmu/mixamo),
//   retargeted (rest-direction corrected, root translation scaled), optionally stretched
//   (--stretch: the paper's §3 cartoon filter + skeletal Laplacian, whose bone stretch the skin
//   follows), then skinned (DQS or LBS) and written as OUTDIR/frame_NNNNNN.ply (or .obj),
//   NNNNNN = the clip's frame number, with OUTDIR/sequence.json: the sequence's rate (the clip's
//   / --every) and the frame numbers, which `toonstage cage-filter` reads.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "core/stretch/stretch_clip.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/character_fit.hpp"
#include "core/surface/mesh_io.hpp"
#include "core/surface/retarget.hpp"
#include "core/surface/skinning.hpp"
#include "firmware-host/cli/command.hpp"
#include "sim/performer/performer.hpp"

namespace fs = std::filesystem;
namespace su = toonstage::surface;

namespace {

struct Options {
  std::string character, motion, output, write_rest, write_cage;
  std::string joint_map = "auto", up_axis = "auto", facing = "auto", group, cache;
  double character_scale = 0.0;
  std::string method = "dqs";
  std::string format = "ply";
  bool stretch = false, no_volume = false;
  double sigma = 0.05, amplitude = 1.0, scale = 0.0;
  int vertices = 6000, start = 0, frames = -1, every = 1;
};

int run(const Options& o) {
  const auto source = toonstage::motion::read_bvh(o.motion);
  su::Character ch;
  std::string how = "built in";
  if (o.character == "performer") {
    toonstage::sim::PerformerOptions po;
    po.target_vertices = o.vertices;
    auto p = toonstage::sim::make_performer(po);
    ch.mesh = std::move(p.mesh);
    ch.skeleton = std::move(p.skeleton);
    ch.weights = std::move(p.weights);
  } else {
    su::CharacterFitOptions fo;
    fo.scale = o.character_scale;
    fo.up_axis = o.up_axis;
    fo.facing = o.facing;
    fo.group = o.group;
    fo.cache_dir = o.cache;
    auto fitted = su::fit_character(o.character, source.skeleton,
                                    su::guess_metres_per_unit(source.skeleton), fo);
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s, up %s, facing %s, scale %.4g; read %.2f s, bind %.2f s",
                  fitted.skin_from_file       ? "the file's skin"
                  : fitted.weights_from_cache ? "heat weights (cached)"
                                              : "heat weights",
                  fitted.up_axis.c_str(), fitted.facing.c_str(), fitted.scale, fitted.read_seconds,
                  fitted.bind_seconds);
    how = buf;
    ch = std::move(fitted.character);
  }
  if (!o.write_rest.empty()) su::write_mesh(o.write_rest, ch.mesh);
  if (!o.write_cage.empty())
    su::write_mesh(o.write_cage, su::make_humanoid_cage(ch.mesh, ch.skeleton));
  su::RetargetOptions ro;
  ro.translation_scale = o.scale;
  su::RetargetReport rr;
  su::JointBinding binding;
  auto clip = su::clip_on_character(source, ch.skeleton, su::load_joint_map(o.joint_map), ro, &rr,
                                    &binding, o.character);
  // The frames to write: --start, then every --every, --frames of them (default: to the end).
  const int total = clip.frame_count();
  if (o.start >= total) {
    throw toonstage::Error("--start " + std::to_string(o.start) +
                           " is past the clip's last frame (" + std::to_string(total) +
                           " frames, 0.." + std::to_string(total - 1) + ")");
  }
  std::vector<int> wanted;
  for (long long t = o.start;
       t < total && (o.frames < 0 || static_cast<long long>(wanted.size()) < o.frames);
       t += o.every)
    wanted.push_back(static_cast<int>(t));
  const int short_by = o.frames < 0 ? 0 : o.frames - static_cast<int>(wanted.size());
  std::printf("character   %s: %d vertices, %d faces, %d joints (%s)\n", o.character.c_str(),
              ch.mesh.vertex_count(), ch.mesh.face_count(), ch.skeleton.size(), how.c_str());
  std::printf(
      "motion      %s: %d frames at %.4g Hz, %d rig joints driven (joint map %s), %zu "
      "follow their parent, scale %.5g\n",
      o.motion.c_str(), source.frame_count(), source.rate(), binding.mapped, o.joint_map.c_str(),
      binding.unmapped.size(), rr.translation_scale);
  toonstage::stretch::StretchResult stretched;
  toonstage::motion::MotionClip filtered;
  if (o.stretch) {
    toonstage::stretch::StretchParams sp;
    sp.filter.sigma_s = o.sigma;
    sp.filter.amplitude = o.amplitude;
    stretched = toonstage::stretch::stretch_clip(clip, sp, &filtered);
    std::printf("stretch     sigma %.3g s, amplitude %.3g: bone ratio %.3f..%.3f\n", o.sigma,
                o.amplitude, stretched.stats.bone_ratio_min, stretched.stats.bone_ratio_max);
  }
  su::SkinningOptions so;
  so.method = o.method == "lbs" ? su::SkinningMethod::kLinear : su::SkinningMethod::kDualQuaternion;
  so.preserve_volume = !o.no_volume;
  su::Skinner skinner(ch.skeleton, ch.mesh.V, ch.weights, so);
  fs::create_directories(o.output);
  su::TriMesh frame = ch.mesh;
  double skin_seconds = 0;
  for (const int t : wanted) {
    const auto t0 = std::chrono::steady_clock::now();
    if (o.stretch) {
      skinner.pose_from_stretched(filtered.frame(t),
                                  stretched.stretched[static_cast<std::size_t>(t)]);
    } else {
      skinner.pose_from_frame(clip.frame(t));
    }
    skinner.skin(frame.V);
    skin_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    frame.N = su::vertex_normals(frame.V, frame.F);
    su::write_mesh(su::sequence_frame_path(o.output, t, "." + o.format), frame);
  }
  // Beside the frames: what they are, for cage-filter (the rate) and for people.
  const double rate = clip.rate() / o.every;
  nlohmann::ordered_json meta;
  meta["rate_hz"] = rate;
  meta["source"] = o.motion;
  meta["source_rate_hz"] = clip.rate();
  meta["source_frames"] = total;
  meta["start"] = o.start;
  meta["every"] = o.every;
  meta["frames"] = wanted;
  meta["format"] = o.format;
  std::ofstream(fs::path(o.output) / "sequence.json") << meta.dump(2) << "\n";
  const int written = static_cast<int>(wanted.size());
  std::printf("wrote       %d frames to %s (%s, %s): source frames %d..%d every %d, %.4g Hz\n",
              written, o.output.c_str(), o.format.c_str(), o.method.c_str(), wanted.front(),
              wanted.back(), o.every, rate);
  if (short_by > 0) {
    std::printf("            %d of the %d frames asked for lie past the clip's end (frame %d)\n",
                short_by, o.frames, total - 1);
  }
  if (written > 0) std::printf("skinning    %.1f us per frame\n", 1e6 * skin_seconds / written);
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "skin", "Skin a character (or the built-in performer) from a BVH clip into a mesh sequence",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("CHARACTER", o->character,
                     "`performer` (built-in procedural performer) or a mesh file: a rigged "
                     "glTF/FBX/Collada keeps its skin, a bare mesh (OBJ, PLY, ...) is fitted and "
                     "bound with heat weights")
          ->required();
      sub.add_option("--joint-map", o->joint_map,
                     "clip joint -> rig joint: a YAML mapping file, or auto (same names, then "
                     "Mixamo), cmu, mixamo")
          ->capture_default_str();
      sub.add_option("--up-axis", o->up_axis, "the character file's up axis")
          ->capture_default_str()
          ->check(CLI::IsMember({"auto", "y", "z", "-y", "-z", "x", "-x"}));
      sub.add_option("--facing", o->facing, "where the upright character faces")
          ->capture_default_str()
          ->check(CLI::IsMember({"auto", "+z", "-z", "+x", "-x"}));
      sub.add_option("--group", o->group, "OBJ: only this group (MakeHuman: body)");
      sub.add_option("--character-scale", o->character_scale,
                     "character file units -> metres (default: fitted to the clip's height)")
          ->check(CLI::NonNegativeNumber);
      sub.add_option("--cache", o->cache, "heat-weight cache folder (default: none)");
      sub.add_option("MOTION", o->motion, "BVH clip, retargeted by joint name")
          ->required()
          ->check(CLI::ExistingFile);
      sub.add_option("-o,--output", o->output,
                     "output folder: frame_NNNNNN.ply|obj (NNNNNN = the clip's frame) and "
                     "sequence.json (rate, frame numbers; read by cage-filter)")
          ->required();
      sub.add_option("--method", o->method, "dqs (dual quaternion) or lbs (linear blend)")
          ->capture_default_str()
          ->check(CLI::IsMember({"dqs", "lbs"}));
      sub.add_option("--format", o->format, "ply or obj")
          ->capture_default_str()
          ->check(CLI::IsMember({"ply", "obj"}));
      sub.add_flag("--stretch", o->stretch,
                   "cartoon-filter and stretch the skeleton first (paper §3)");
      sub.add_option("--sigma", o->sigma, "stretch: LoG sigma in seconds")
          ->capture_default_str()
          ->check(CLI::Range(0.001, 2.0));
      sub.add_option("--amplitude", o->amplitude, "stretch: LoG amplitude")
          ->capture_default_str()
          ->check(CLI::Range(-10.0, 10.0));
      sub.add_flag("--no-volume", o->no_volume, "stretched bones do not squash across");
      sub.add_option("--vertices", o->vertices, "performer: vertex budget")
          ->capture_default_str()
          ->check(CLI::Range(800, 80000));
      sub.add_option("--scale", o->scale,
                     "BVH units -> character units (default: from the rest poses)");
      sub.add_option("--start", o->start, "first frame of the clip to write (0-based)")
          ->capture_default_str()
          ->check(CLI::NonNegativeNumber);
      sub.add_option("--frames", o->frames,
                     "number of frames to write, at least 1 (default: all to the clip's end; "
                     "fewer when the clip ends first, and the output says so)")
          ->check(CLI::Range(1, 1 << 30));
      sub.add_option("--write-rest", o->write_rest,
                     "also write the bind-pose mesh (for cage-filter --bind)");
      sub.add_option("--write-cage", o->write_cage,
                     "also write the fitted humanoid cage of the bind pose");
      sub.add_option("--every", o->every, "write every Nth frame (the sequence's rate: clip / N)")
          ->capture_default_str()
          ->check(CLI::Range(1, 1 << 30));
      return [o] { return run(*o); };
    });

}  // namespace
