// toonstage render: toon frames (paper §4.2) of a mesh or a mesh sequence, from a calibrated
// stage camera or an automatic virtual camera, optionally over that camera's live frame.
// With --clip the input is a character (`performer` or any mesh file, as for `toonstage skin`
// and the daemon's character:), posed at --frame of the BVH clip through --joint-map.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/appearance/camera.hpp"
#include "core/appearance/colour_io.hpp"
#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "core/render/frame_encode.hpp"
#include "core/render/toon_map.hpp"
#include "core/render/toon_renderer.hpp"
#include "core/surface/character_fit.hpp"
#include "core/surface/mesh.hpp"
#include "core/surface/mesh_io.hpp"
#include "firmware-host/cli/command.hpp"
#include "sim/performer/performer.hpp"

namespace fs = std::filesystem;
namespace ta = toonstage::appearance;
namespace tr = toonstage::render;
namespace ts = toonstage::surface;

namespace {

struct Options {
  std::string input;
  std::string colours;
  std::string camera;
  std::string background;
  std::string toon_map;
  std::string output;
  std::string mode = "toon";
  std::string format = "png";
  std::vector<double> light;
  double beta = 0.0;
  double outline = 3.0;
  int width = 0, height = 0;
  int jpeg_quality = 90;
  double fov = 35.0;
  // --clip: pose the character INPUT at --frame of this BVH clip.
  std::string clip, joint_map = "auto", up_axis = "auto", facing = "auto", group, cache;
  int frame = 0;
  double character_scale = 0.0;
  // The toon-only flags the user gave (refused in colour mode, which has no toon shading).
  std::vector<std::string> toon_flags_given;
};

// A virtual camera in front of the figure (+Z, the performer's facing), a little to its left
// and above, framing its bounding box.
ta::Camera auto_camera(const ts::TriMesh& mesh, int w, int h, double fov_deg) {
  const auto b = ts::bounds(mesh.V);
  const Eigen::Vector3d lo = b.row(0), hi = b.row(1);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-3);
  const double fov = fov_deg * M_PI / 180.0;
  const double aspect = static_cast<double>(w) / h;
  const double half = std::min(fov, 2 * std::atan(std::tan(fov / 2) * aspect)) / 2;
  const double dist = 1.05 * radius / std::sin(half);
  const Eigen::Vector3d dir = Eigen::Vector3d(0.35, 0.2, 1.0).normalized();
  const Eigen::Vector3d eye = centre + dist * dir;
  return ta::Camera::look_at("virtual", w, h, fov_deg, {eye.x(), eye.y(), eye.z()},
                             {centre.x(), centre.y(), centre.z()});
}

// The character (`performer` or a file, fitted as the daemon and `skin` fit it) skinned at frame
// o.frame of the clip.
ts::TriMesh pose_character(const Options& o) {
  const auto clip = toonstage::motion::read_bvh(o.clip);
  if (o.frame < 0 || o.frame >= clip.frame_count()) {
    throw toonstage::Error("--frame " + std::to_string(o.frame) + ": " + o.clip +
                           " has frames 0.." + std::to_string(clip.frame_count() - 1));
  }
  ts::Character ch;
  if (o.input == "performer") {
    auto p = toonstage::sim::make_performer();
    ch.mesh = std::move(p.mesh);
    ch.skeleton = std::move(p.skeleton);
    ch.weights = std::move(p.weights);
  } else {
    ts::CharacterFitOptions fo;
    fo.scale = o.character_scale;
    fo.up_axis = o.up_axis;
    fo.facing = o.facing;
    fo.group = o.group;
    fo.cache_dir = o.cache;
    ch = ts::fit_character(o.input, clip.skeleton, ts::guess_metres_per_unit(clip.skeleton), fo)
             .character;
  }
  const auto on_rig = ts::clip_on_character(clip, ch.skeleton, ts::load_joint_map(o.joint_map), {},
                                            nullptr, nullptr, o.input);
  ts::Skinner skinner(ch.skeleton, ch.mesh.V, ch.weights);
  skinner.pose_from_frame(on_rig.frame(o.frame));
  ts::TriMesh m = ch.mesh;
  skinner.skin(m.V);
  m.N = ts::vertex_normals(m.V, m.F);
  return m;
}

int run(const Options& o) {
  if (o.output.empty()) throw toonstage::Error("-o OUT.png|OUT.jpg|DIR is required");
  if (o.width < 0 || o.height < 0 || o.width > 8192 || o.height > 8192)
    throw toonstage::Error("--width/--height must be in 1..8192");
  if (o.mode == "colour" && !o.toon_flags_given.empty()) {
    throw toonstage::Error(o.toon_flags_given.front() +
                           " applies to toon shading only; --mode colour renders the vertex "
                           "colours unshaded (drop the flag or use --mode toon)");
  }

  // Frames: one mesh file, a folder of OBJ/PLY frames, or (--clip) a character posed by a clip.
  const bool posed = !o.clip.empty();
  const bool sequence = !posed && fs::is_directory(o.input);
  std::unique_ptr<ts::MeshSequenceReader> seq;
  int frames = 1;
  if (sequence) {
    seq = std::make_unique<ts::MeshSequenceReader>(o.input);
    frames = seq->frame_count();
  } else if (o.input != "performer" && !fs::exists(o.input)) {
    throw toonstage::Error("no such mesh file or folder: " + o.input);
  }
  ts::TriMesh posed_mesh;
  if (posed) posed_mesh = pose_character(o);
  auto load = [&](int i) {
    if (posed) return posed_mesh;
    return sequence ? seq->read(i) : ts::read_mesh(o.input);
  };
  ts::TriMesh first = load(0);

  Eigen::MatrixXf colours;
  if (!o.colours.empty()) colours = ta::read_vertex_colours(o.colours, first.vertex_count());

  tr::ToonParams params;
  params.beta = o.beta;
  params.outline_width_px = o.outline;
  if (!o.toon_map.empty()) params.toon_map = tr::load_toon_map(o.toon_map);
  if (!o.light.empty()) {
    if (o.light.size() != 3) throw toonstage::Error("--light takes three numbers x,y,z");
    params.light_dir = {o.light[0], o.light[1], o.light[2]};
  }

  ta::Camera cam;
  int w = o.width, h = o.height;
  if (!o.camera.empty()) {
    cam = ta::load_camera(o.camera);
    if (w == 0 && h == 0) w = cam.width, h = cam.height;
  }
  if (w == 0 || h == 0) {
    w = w ? w : 1280;
    h = h ? h : 720;
  }
  if (o.camera.empty()) cam = auto_camera(first, w, h, o.fov);

  cv::Mat background;
  if (!o.background.empty()) {
    background = cv::imread(o.background, cv::IMREAD_COLOR);
    if (background.empty()) throw toonstage::Error("cannot read background image " + o.background);
  }

  const fs::path out(o.output);
  if (sequence && out.has_extension() && !fs::is_directory(out)) {
    throw toonstage::Error("a folder of frames renders into a folder (frame_NNNNNN." + o.format +
                           "): -o " + o.output + " names a file; give a folder name");
  }
  const bool out_is_dir = sequence || fs::is_directory(out) || !out.has_extension();
  if (out_is_dir) fs::create_directories(out);
  tr::ToonRenderer renderer(w, h);
  renderer.set_params(params);
  for (int i = 0; i < frames; ++i) {
    ts::TriMesh mesh = i == 0 ? first : load(i);
    if (colours.rows() > 0) mesh.C = colours;
    const cv::Mat frame = o.mode == "colour" ? renderer.render_colour(mesh, cam, {}, background)
                                             : renderer.render_toon(mesh, cam, background);
    fs::path file = out;
    if (out_is_dir) {
      char name[64];
      std::snprintf(name, sizeof name, "frame_%06d.%s", i, o.format.c_str());
      file = out / name;
    }
    tr::write_frame(frame, file, o.jpeg_quality);
  }
  char shading[64] = "";
  if (o.mode == "toon")
    std::snprintf(shading, sizeof shading, ", beta %.2f, outline %.3g px", o.beta, o.outline);
  std::printf("rendered %d frame%s %dx%d (%s%s, %s) to %s\n", frames, frames == 1 ? "" : "s", w, h,
              o.mode.c_str(), shading, renderer.gl_renderer().c_str(), o.output.c_str());
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "render", "Render toon (or photo-real) frames of a mesh or mesh sequence to PNG/JPEG",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("MESH", o->input,
                     "Mesh file (OBJ, PLY, glTF...) or folder of OBJ/PLY frames; with --clip a "
                     "character: `performer` or a mesh file (rigged, or bare: fitted and bound "
                     "with heat weights)")
          ->required();
      sub.add_option("--clip", o->clip, "BVH clip that poses the character MESH (see --frame)")
          ->check(CLI::ExistingFile);
      sub.add_option("--frame", o->frame, "--clip: the clip's frame (0-based)")
          ->capture_default_str()
          ->check(CLI::NonNegativeNumber);
      sub.add_option("--joint-map", o->joint_map,
                     "--clip: clip joint -> rig joint: a YAML mapping file, or auto, cmu, mixamo")
          ->capture_default_str();
      sub.add_option("--up-axis", o->up_axis, "--clip: the character file's up axis")
          ->capture_default_str()
          ->check(CLI::IsMember({"auto", "y", "z", "-y", "-z", "x", "-x"}));
      sub.add_option("--facing", o->facing, "--clip: where the upright character faces")
          ->capture_default_str()
          ->check(CLI::IsMember({"auto", "+z", "-z", "+x", "-x"}));
      sub.add_option("--group", o->group, "--clip: OBJ group of the character (MakeHuman: body)");
      sub.add_option("--character-scale", o->character_scale,
                     "--clip: character units -> metres (default: fitted to the clip's height)")
          ->check(CLI::NonNegativeNumber);
      sub.add_option("--cache", o->cache, "--clip: heat-weight cache folder (default: none)");
      sub.add_option("--colors,--colours", o->colours,
                     "Per-vertex colours: text 'r g b' lines (linear RGB) or a coloured mesh");
      sub.add_option("--camera", o->camera,
                     "Calibrated camera (OpenCV YAML); default: a virtual camera framing the mesh");
      sub.add_option("--background", o->background,
                     "Image to composite over (e.g. the camera's live frame)");
      std::vector<CLI::Option*> toon_only;
      toon_only.push_back(sub.add_option("--beta", o->beta, "toon: video colour share in [0, 1]")
                              ->capture_default_str()
                              ->check(CLI::Range(0.0, 1.0)));
      toon_only.push_back(sub.add_option("--toon-map", o->toon_map,
                                         "toon: toon map YAML (default: blue-to-black)"));
      toon_only.push_back(
          sub.add_option("--outline", o->outline, "toon: outline width in pixels (0 = none)")
              ->capture_default_str()
              ->check(CLI::Range(0.0, 16.0)));
      toon_only.push_back(sub.add_option("--light", o->light,
                                         "toon: direction towards the light, camera space: x,y,z "
                                         "(default: the renderer's key light)")
                              ->delimiter(','));
      sub.add_option("--width", o->width, "Output width (default: camera's, or 1280)");
      sub.add_option("--height", o->height, "Output height (default: camera's, or 720)");
      sub.add_option("--fov", o->fov, "Virtual camera vertical field of view, degrees")
          ->capture_default_str()
          ->check(CLI::Range(5.0, 150.0));
      sub.add_option("--mode", o->mode,
                     "toon, or colour: the vertex colours unshaded (the toon: flags are refused)")
          ->capture_default_str()
          ->check(CLI::IsMember({"toon", "colour"}));
      sub.add_option("--format", o->format, "Frame format for folder output")
          ->capture_default_str()
          ->check(CLI::IsMember({"png", "jpg"}));
      sub.add_option("--jpeg-quality", o->jpeg_quality, "JPEG quality")
          ->capture_default_str()
          ->check(CLI::Range(1, 100));
      sub.add_option("-o,--output", o->output,
                     "OUT.png or OUT.jpg for one mesh; a folder (created) for a folder of frames")
          ->required();
      return [o, toon_only] {
        for (const CLI::Option* opt : toon_only)
          if (opt->count() > 0) o->toon_flags_given.push_back(opt->get_name());
        return run(*o);
      };
    });

}  // namespace
