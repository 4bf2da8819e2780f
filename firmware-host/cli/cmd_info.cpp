// toonstage info: what a BVH or C3D file holds (skeleton or markers, frames, rate, units, and
// a C3D's segment rotations), as text or as one JSON object (--json) with at least format,
// frames, rate, joints|markers, units (and "rotations" when a C3D has them).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "firmware-host/cli/command.hpp"

namespace fs = std::filesystem;
namespace mo = toonstage::motion;

namespace {

// "bvh" or "c3d", by extension first, then by content (C3D byte 2 is 0x50; BVH starts with
// HIERARCHY).
std::string detect_format(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  if (e == ".bvh" || e == ".c3d") return e.substr(1);
  std::ifstream in(p, std::ios::binary);
  if (!in) throw toonstage::Error("cannot open " + p.string());
  char head[16] = {};
  in.read(head, sizeof head);
  const std::string s(head, static_cast<std::size_t>(in.gcount()));
  if (s.size() >= 2 && static_cast<unsigned char>(s[1]) == 0x50) return "c3d";
  if (s.find("HIERARCHY") != std::string::npos) return "bvh";
  throw toonstage::Error(p.string() + ": neither BVH nor C3D");
}

int run(const std::string& file, bool json) {
  const std::string format = detect_format(file);
  nlohmann::ordered_json j;
  j["file"] = file;
  j["format"] = format;
  if (format == "bvh") {
    const mo::MotionClip clip = mo::read_bvh(file);
    const auto& s = clip.skeleton;
    nlohmann::json joints = nlohmann::json::array();
    int end_sites = 0;
    for (const auto& jt : s.joints()) {
      if (jt.is_end_site) {
        ++end_sites;
      } else {
        joints.push_back(jt.name);
      }
    }
    j["frames"] = clip.frame_count();
    j["rate"] = clip.rate();
    j["frame_time"] = clip.frame_time;
    j["duration_s"] = clip.frame_count() * clip.frame_time;
    j["joints"] = joints;
    j["end_sites"] = end_sites;
    j["channels"] = s.channel_count();
    j["root"] = s.joint(0).name;
    j["units"] = "unspecified";  // BVH carries no unit; CMU cgspeed files are ~0.0564 m/unit
    if (!json) {
      std::printf("%s: BVH, %d joints (+%d end sites, root %s), %d channels\n", file.c_str(),
                  static_cast<int>(joints.size()), end_sites, s.joint(0).name.c_str(),
                  s.channel_count());
      char ft[32];
      const auto r = std::to_chars(ft, ft + sizeof ft, clip.frame_time);  // as written
      *r.ptr = '\0';
      std::printf("  %d frames at %.6g Hz (Frame Time %s s), %.3f s\n", clip.frame_count(),
                  clip.rate(), ft, clip.frame_count() * clip.frame_time);
      std::printf("  joints:");
      for (const auto& n : joints) std::printf(" %s", n.get<std::string>().c_str());
      std::printf("\n");
    }
  } else {
    mo::C3dReadOptions o;
    o.read_points = false;
    const mo::C3dFile c = mo::read_c3d(file, o);
    j["frames"] = c.frame_count();
    j["rate"] = c.rate;
    j["markers"] = c.labels;
    j["units"] = c.units;
    j["first_frame"] = c.first_frame;
    j["processor"] = mo::to_string(c.processor);
    j["storage"] = c.float_storage ? "float" : "integer";
    j["point_scale"] = c.point_scale;
    // The header's count is over all channels; per channel it is ANALOG:RATE / POINT:RATE.
    int channels = 0;
    if (const auto* used = c.parameter("ANALOG", "USED"); used && !used->numbers.empty()) {
      channels = static_cast<int>(used->numbers[0]);
    }
    const int per_channel = channels > 0 ? c.analog_per_frame / channels
                            : c.rate > 0 ? static_cast<int>(std::lround(c.analog_rate / c.rate))
                                         : 0;
    j["analog_channels"] = channels;
    j["analog_samples_per_channel_per_frame"] = per_channel;
    j["analog_samples_per_frame"] = c.analog_per_frame;  // all channels together
    j["analog_rate"] = c.analog_rate;
    if (c.rotation_count() > 0) {
      j["rotations"] = {{"segments", c.rotation_labels},
                        {"frames", c.rotation_frame_count()},
                        {"rate", c.rotation_rate},
                        {"per_frame", c.rotation_ratio}};
    }
    j["warnings"] = c.warnings;
    if (!json) {
      std::printf("%s: C3D (%s, %s storage, POINT:SCALE %g)\n", file.c_str(),
                  mo::to_string(c.processor), c.float_storage ? "float" : "integer", c.point_scale);
      std::printf("  %d markers, %d frames at %.6g Hz from frame %lld, units %s\n", c.point_count(),
                  c.frame_count(), c.rate, static_cast<long long>(c.first_frame), c.units.c_str());
      if (channels > 0 || c.analog_per_frame > 0) {
        std::printf(
            "  analog: %d channels at %.6g Hz, %d samples per channel per frame (%d in all)\n",
            channels, c.analog_rate, per_channel, c.analog_per_frame);
      } else {
        std::printf("  analog: none\n");
      }
      std::printf("  markers:");
      for (const auto& l : c.labels) std::printf(" %s", l.c_str());
      std::printf("\n");
      if (c.rotation_count() > 0) {
        std::printf("  rotations: %d segments, %d frames at %.6g Hz (%d per frame)\n",
                    c.rotation_count(), c.rotation_frame_count(), c.rotation_rate,
                    c.rotation_ratio);
        std::printf("  segments:");
        for (const auto& l : c.rotation_labels) std::printf(" %s", l.c_str());
        std::printf("\n");
      }
      for (const auto& w : c.warnings) std::printf("  warning: %s\n", w.c_str());
    }
  }
  if (json) std::printf("%s\n", j.dump(2).c_str());
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "info", "Describe a BVH or C3D file", [](CLI::App& sub) -> toonstage::cli::Runner {
      auto file = std::make_shared<std::string>();
      auto json = std::make_shared<bool>(false);
      sub.add_option("FILE", *file, "A .bvh or .c3d file")->required();
      sub.add_flag("--json", *json,
                   "One JSON object: format, frames, rate, "
                   "joints (BVH) or markers (C3D), units, ...");
      return [file, json] { return run(*file, *json); };
    });

}  // namespace
