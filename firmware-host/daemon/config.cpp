#include "firmware-host/daemon/config.hpp"

#include "core/common/log.hpp"
#include "core/surface/joint_map.hpp"
#include "firmware-host/daemon/auth.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace toonstage::host {

stretch::StretchParams stretch_params(const LiveParams& p, std::vector<stretch::JointEdit> edits) {
  stretch::StretchParams s = kStylizerDefaults;
  s.filter.sigma_s = p.sigma_s;
  s.filter.amplitude = p.amplitude;
  s.filter.support_sigmas = p.support_sigmas;
  s.filter.mode = p.filter_mode == "live" ? filter::FilterMode::kLive : filter::FilterMode::kReview;
  s.effectors.weight = p.effector_weight;  // 0: no effector targets (the layout stays)
  s.elongation.gain = p.elongation_gain;   // 0: no elongation
  s.elongation.clamp = p.elongation_clamp;
  s.smooth_iterations = p.smooth_iterations;
  s.edits = std::move(edits);
  return s;
}

bool LiveParams::operator==(const LiveParams& o) const {
  return filter_mode == o.filter_mode && sigma_s == o.sigma_s && amplitude == o.amplitude &&
         support_sigmas == o.support_sigmas && effector_weight == o.effector_weight &&
         elongation_gain == o.elongation_gain && elongation_clamp == o.elongation_clamp &&
         smooth_iterations == o.smooth_iterations && beta == o.beta && mu == o.mu &&
         diffusion_iterations == o.diffusion_iterations && toon_map == o.toon_map &&
         outline == o.outline;
}

const std::vector<LiveParamSpec>& live_param_specs() {
  static const std::vector<LiveParamSpec> specs = {
      {"filter.mode", "choice", 0, 0, "review|live",
       "review: centred LoG (lookahead support·σ); live: shortened lookahead"},
      {"filter.sigma_s", "number", 0.005, 0.5, "", "LoG width σ in seconds"},
      {"filter.amplitude", "number", 0.0, 10.0, "", "cartoon filter amplitude A"},
      {"filter.support_sigmas", "number", 1.0, 5.0, "", "kernel half-support in σ"},
      {"stretch.effector_weight", "number", 0.0, 1000.0, "",
       "q_l: weight of the cartoon-filtered end-effector targets (0: none)"},
      {"stretch.elongation_gain", "number", 0.0, 1.0, "",
       "elongation along the bone per unit of limb speed, s (0: none)"},
      {"stretch.elongation_clamp", "number", 0.0, 3.0, "", "largest relative elongation"},
      {"stretch.smooth_iterations", "integer", 0, 20, "",
       "temporal smoothing passes after the solve (+1 frame of lookahead each)"},
      {"appearance.beta", "number", 0.0, 1.0, "", "β: video colour vs toon map"},
      {"appearance.mu", "number", 0.0, 1.0, "", "μ: diffusion–contraction damping"},
      {"appearance.iterations", "integer", 0, 50, "", "diffusion–contraction passes"},
      {"render.toon_map", "colours", 1, 16, "", "toon map steps, dark to lit, #rrggbb"},
      {"render.outline", "boolean", 0, 1, "", "black silhouette outline"},
  };
  return specs;
}

bool is_hex_colour(const std::string& s) {
  if (s.size() != 7 || s[0] != '#') return false;
  for (std::size_t i = 1; i < 7; ++i) {
    if (!std::isxdigit(static_cast<unsigned char>(s[i]))) return false;
  }
  return true;
}

namespace {

// Typed access to the LiveParams field behind a spec key.
struct FieldRef {
  std::string* str = nullptr;
  double* num = nullptr;
  int* integer = nullptr;
  bool* flag = nullptr;
  std::vector<std::string>* colours = nullptr;
};

FieldRef field(LiveParams& p, const std::string& key) {
  FieldRef r;
  if (key == "filter.mode") r.str = &p.filter_mode;
  if (key == "filter.sigma_s") r.num = &p.sigma_s;
  if (key == "filter.amplitude") r.num = &p.amplitude;
  if (key == "filter.support_sigmas") r.num = &p.support_sigmas;
  if (key == "stretch.effector_weight") r.num = &p.effector_weight;
  if (key == "stretch.elongation_gain") r.num = &p.elongation_gain;
  if (key == "stretch.elongation_clamp") r.num = &p.elongation_clamp;
  if (key == "stretch.smooth_iterations") r.integer = &p.smooth_iterations;
  if (key == "appearance.beta") r.num = &p.beta;
  if (key == "appearance.mu") r.num = &p.mu;
  if (key == "appearance.iterations") r.integer = &p.diffusion_iterations;
  if (key == "render.toon_map") r.colours = &p.toon_map;
  if (key == "render.outline") r.flag = &p.outline;
  return r;
}

std::vector<std::string> split_choices(const char* c) {
  std::vector<std::string> out;
  std::stringstream s(c);
  std::string item;
  while (std::getline(s, item, '|')) out.push_back(item);
  return out;
}

std::string range_text(const LiveParamSpec& s) {
  std::ostringstream o;
  o << "[" << s.min << ", " << s.max << "]";
  return o.str();
}

}  // namespace

nlohmann::json to_json(const LiveParams& p) {
  LiveParams copy = p;
  nlohmann::json j = nlohmann::json::object();
  for (const auto& s : live_param_specs()) {
    FieldRef f = field(copy, s.key);
    if (f.str) j[s.key] = *f.str;
    if (f.num) j[s.key] = *f.num;
    if (f.integer) j[s.key] = *f.integer;
    if (f.flag) j[s.key] = *f.flag;
    if (f.colours) j[s.key] = *f.colours;
  }
  j["version"] = p.version;
  return j;
}

bool apply_json(const nlohmann::json& patch, LiveParams& base, std::string* error) {
  auto bad = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!patch.is_object()) return bad("expected a JSON object of parameter keys");
  LiveParams next = base;
  for (const auto& [key, value] : patch.items()) {
    const auto& specs = live_param_specs();
    auto it = std::find_if(specs.begin(), specs.end(),
                           [&name = key](const LiveParamSpec& s) { return name == s.key; });
    if (it == specs.end()) return bad("unknown parameter '" + key + "'");
    const LiveParamSpec& s = *it;
    FieldRef f = field(next, key);
    if (f.num) {
      if (!value.is_number()) return bad("'" + key + "' must be a number");
      const double v = value.get<double>();
      if (!(v >= s.min && v <= s.max)) return bad("'" + key + "' out of range " + range_text(s));
      *f.num = v;
    } else if (f.integer) {
      if (!value.is_number_integer()) return bad("'" + key + "' must be an integer");
      const auto v = value.get<std::int64_t>();
      if (v < s.min || v > s.max) return bad("'" + key + "' out of range " + range_text(s));
      *f.integer = static_cast<int>(v);
    } else if (f.flag) {
      if (!value.is_boolean()) return bad("'" + key + "' must be true or false");
      *f.flag = value.get<bool>();
    } else if (f.str) {
      if (!value.is_string()) return bad("'" + key + "' must be a string");
      const auto allowed = split_choices(s.choices);
      const auto v = value.get<std::string>();
      if (std::find(allowed.begin(), allowed.end(), v) == allowed.end())
        return bad("'" + key + "' must be one of " + s.choices);
      *f.str = v;
    } else if (f.colours) {
      if (!value.is_array()) return bad("'" + key + "' must be a list of \"#rrggbb\" colours");
      if (value.size() < s.min || value.size() > s.max)
        return bad("'" + key + "' needs " + range_text(s) + " colours");
      std::vector<std::string> c;
      for (const auto& item : value) {
        if (!item.is_string() || !is_hex_colour(item.get<std::string>()))
          return bad("'" + key + "' items must be \"#rrggbb\" strings");
        c.push_back(item.get<std::string>());
      }
      *f.colours = std::move(c);
    }
  }
  next.version = base.version + 1;
  base = std::move(next);
  return true;
}

std::filesystem::path DaemonConfig::resolve(const std::string& p) const {
  if (p.empty()) return {};
  std::filesystem::path path(p);
  if (path.is_absolute()) return path;
  return base_dir / path;
}

namespace {

void read_live_params(std::map<std::string, ConfigSection>& sections, LiveParams& p) {
  for (const auto& s : live_param_specs()) {
    const std::string key = s.key;
    const auto dot = key.find('.');
    ConfigSection& sec = sections.at(key.substr(0, dot));
    const std::string leaf = key.substr(dot + 1);
    FieldRef f = field(p, key);
    if (f.num) *f.num = sec.number(leaf, *f.num, s.min, s.max);
    if (f.integer)
      *f.integer = static_cast<int>(sec.integer(leaf, *f.integer, static_cast<std::int64_t>(s.min),
                                                static_cast<std::int64_t>(s.max)));
    if (f.flag) *f.flag = sec.boolean(leaf, *f.flag);
    if (f.str) *f.str = sec.choice(leaf, *f.str, split_choices(s.choices));
    if (f.colours) {
      *f.colours = sec.string_list(leaf, *f.colours, static_cast<std::size_t>(s.min),
                                   static_cast<std::size_t>(s.max));
      for (const auto& c : *f.colours) {
        if (!is_hex_colour(c)) sec.fail(leaf, "'" + c + "' is not a #rrggbb colour");
      }
    }
  }
}

}  // namespace

DaemonConfig parse_config(const std::string& text, const std::string& file,
                          std::vector<KeyRecord>* keys, const std::filesystem::path& base_dir) {
  YAML::Node root = parse_yaml(text, file);
  ConfigSection top(root, "", file, 1, keys);
  DaemonConfig c;
  c.file = file;
  c.base_dir = base_dir;
  // A file the configuration names as an input must exist (checked when the folder relative
  // paths resolve against is known, i.e. for a configuration file).
  auto require_file = [&](const ConfigSection& sec, const std::string& key,
                          const std::string& value) {
    if (base_dir.empty() || value.empty()) return;
    std::error_code ec;
    const auto path = c.resolve(value);
    if (!std::filesystem::is_regular_file(path, ec))
      sec.fail(key, "no such file: " + path.string());
  };

  std::map<std::string, ConfigSection> s;
  for (const char* name :
       {"stage", "markers", "sync", "performer", "character", "pipeline", "filter", "stretch",
        "surface", "appearance", "render", "monitor", "osc", "vmc", "recorder", "daemon"}) {
    s.emplace(name, top.section(name));
  }

  auto& stage = s.at("stage");
  c.stage_name = stage.string("name", c.stage_name);

  auto& m = s.at("markers");
  c.markers.backend = m.choice("backend", c.markers.backend,
                               {"usb-hub", "hub-emulator", "c3d-playback", "bvh-playback"});
  c.markers.device = m.string("device", c.markers.device);
  c.markers.file = m.string("file", c.markers.file);
  c.markers.marker_set = m.string("marker_set", c.markers.marker_set);
  c.markers.rate_hz = m.number("rate_hz", c.markers.rate_hz, 1.0, 1000.0);
  c.markers.loop = m.boolean("loop", c.markers.loop);
  c.markers.noise_mm = m.number("noise_mm", c.markers.noise_mm, 0.0, 50.0);
  c.markers.dropout = m.number("dropout", c.markers.dropout, 0.0, 0.9);
  c.markers.up_axis = m.choice("up_axis", c.markers.up_axis, {"auto", "y", "z"});
  {
    auto f = m.section("faults");
    auto& mf = c.markers.faults;
    mf.unplug_every_s = f.number("unplug_every_s", mf.unplug_every_s, 0.0, 3600.0);
    mf.unplug_s = f.number("unplug_s", mf.unplug_s, 0.05, 60.0);
    mf.corrupt_ratio = f.number("corrupt_ratio", mf.corrupt_ratio, 0.0, 0.5);
    mf.drop_ratio = f.number("drop_ratio", mf.drop_ratio, 0.0, 0.5);
    mf.clock_drift_ppm = f.number("clock_drift_ppm", mf.clock_drift_ppm, -1000.0, 1000.0);
    mf.absent_s = f.number("absent_s", mf.absent_s, 0.0, 3600.0);
    mf.long_unplug_every_s = f.number("long_unplug_every_s", mf.long_unplug_every_s, 0.0, 86400.0);
    mf.long_unplug_s = f.number("long_unplug_s", mf.long_unplug_s, 0.05, 600.0);
    f.finish();
    const bool any = mf.unplug_every_s > 0 || mf.corrupt_ratio > 0 || mf.drop_ratio > 0 ||
                     mf.clock_drift_ppm != 0 || mf.absent_s > 0 || mf.long_unplug_every_s > 0;
    if (any && c.markers.backend != "hub-emulator")
      m.fail("faults", "fault injection needs backend hub-emulator");
    // The unplug lengths have non-zero defaults, so they count as fault injection when written.
    for (const char* k : {"unplug_s", "long_unplug_s"})
      if (f.has(k) && c.markers.backend != "hub-emulator")
        f.fail(k, "fault injection needs backend hub-emulator");
  }
  if ((c.markers.backend == "c3d-playback" || c.markers.backend == "bvh-playback") &&
      c.markers.file.empty()) {
    m.fail("file", "backend " + c.markers.backend + " needs a file");
  }
  require_file(m, "file", c.markers.file);
  require_file(m, "marker_set", c.markers.marker_set);

  std::set<std::string> camera_names;
  for (auto& cam : top.list("cameras", 16)) {
    CameraConfig cc;
    cc.name = cam.string("name", "");
    if (cc.name.empty()) cam.fail("name", "every camera needs a name");
    if (!camera_names.insert(cc.name).second)
      cam.fail("name", "duplicate camera '" + cc.name + "'");
    cc.backend = cam.choice("backend", cc.backend, {"v4l2", "aravis", "sim"});
    cc.device = cam.string("device", cc.device);
    cc.calibration = cam.string("calibration", cc.calibration);
    cc.width = static_cast<int>(cam.integer("width", cc.width, 16, 8192));
    cc.height = static_cast<int>(cam.integer("height", cc.height, 16, 8192));
    cc.fps = cam.number("fps", cc.fps, 1.0, 500.0);
    cc.pixel_format =
        cam.choice("pixel_format", cc.pixel_format, {"bgr8", "gray8", "yuyv", "mjpeg"});
    // The simulated camera renders BGR and converts to grey; it has no YUYV or MJPEG path.
    if (cc.backend == "sim" && cc.pixel_format != "bgr8" && cc.pixel_format != "gray8")
      cam.fail("pixel_format", "backend sim produces bgr8 or gray8 only, not " + cc.pixel_format);
    require_file(cam, "calibration", cc.calibration);
    cc.triggered = cam.boolean("triggered", cc.triggered);
    {
      auto f = cam.section("faults");
      cc.stall_at_s = f.number("stall_at_s", cc.stall_at_s, 0.0, 86400.0);
      cc.stall_s = f.number("stall_s", cc.stall_s, 0.01, 600.0);
      f.finish();
      if (cc.stall_at_s > 0 && cc.backend != "sim")
        cam.fail("faults", "fault injection needs backend sim");
    }
    if (cc.backend == "v4l2" && cc.device.empty()) cam.fail("device", "v4l2 needs /dev/videoN");
    cam.finish();
    c.cameras.push_back(std::move(cc));
  }

  auto& y = s.at("sync");
  c.sync.backend = y.choice("backend", c.sync.backend, {"gpiod", "sim"});
  c.sync.chip = y.string("chip", c.sync.chip);
  c.sync.line = static_cast<int>(y.integer("line", c.sync.line, 0, 1023));
  c.sync.rate_hz = y.number("rate_hz", c.sync.rate_hz, 1.0, 1000.0);

  auto& pf = s.at("performer");
  c.performer.seconds = pf.number("seconds", c.performer.seconds, 1.0, 3600.0);
  c.performer.seed =
      static_cast<std::uint32_t>(pf.integer("seed", c.performer.seed, 0, 0xffffffffLL));
  c.performer.subdivisions =
      static_cast<int>(pf.integer("subdivisions", c.performer.subdivisions, 0, 3));
  c.performer.step_m = pf.number("step_m", c.performer.step_m, -10.0, 10.0);
  c.performer.step_interval_s =
      pf.number("step_interval_s", c.performer.step_interval_s, 0.01, 60.0);

  auto& ch = s.at("character");
  {
    auto& k = c.character;
    k.file = ch.string("file", k.file);
    require_file(ch, "file", k.file);
    std::vector<ConfigSection::NamePair> pairs;
    k.joint_map = ch.string_or_map("joint_map", k.joint_map, pairs);
    k.joint_map_inline = std::move(pairs);
    k.joint_map_line = ch.line_of("joint_map");
    if (k.joint_map.empty() && k.joint_map_inline.empty())
      ch.fail("joint_map", "auto, cmu, mixamo, a joint-map file or an inline mapping");
    if (!k.joint_map.empty() && !surface::is_builtin_joint_map(k.joint_map)) {
      require_file(ch, "joint_map", k.joint_map);
      // Its syntax is checked now (its names only against the skeletons, at start).
      if (!base_dir.empty()) {
        try {
          (void)surface::read_joint_map(c.resolve(k.joint_map));
        } catch (const Error& e) {
          ch.fail("joint_map", e.what());
        }
      }
    }
    k.scale = ch.number("scale", k.scale, 0.0, 1000.0);
    k.up_axis = ch.choice("up_axis", k.up_axis, {"auto", "y", "z", "-y", "-z", "x", "-x"});
    k.facing = ch.choice("facing", k.facing, {"auto", "+z", "-z", "+x", "-x"});
    k.group = ch.string("group", k.group);
    k.heat = ch.number("heat", k.heat, 0.01, 100.0);
    k.cage = ch.string("cage", k.cage);
    if (k.cage.empty()) ch.fail("cage", "humanoid, box or a cage mesh file");
    if (k.cage != "humanoid" && k.cage != "box") require_file(ch, "cage", k.cage);
    // The performer takes a joint map and a cage; the fit keys need a file.
    const bool file_keys = ch.has("scale") || ch.has("up_axis") || ch.has("facing") ||
                           ch.has("group") || ch.has("heat");
    if (k.file.empty() && file_keys)
      ch.fail("file", "the character keys apply to a character file; none is given");
  }

  auto& pl = s.at("pipeline");
  c.pipeline.queue_depth =
      static_cast<int>(pl.integer("queue_depth", c.pipeline.queue_depth, 1, 256));
  c.pipeline.max_skew_ms = pl.number("max_skew_ms", c.pipeline.max_skew_ms, 0.1, 1000.0);
  c.pipeline.watchdog_stall_s =
      pl.number("watchdog_stall_s", c.pipeline.watchdog_stall_s, 0.1, 600.0);
  c.pipeline.realtime_priority =
      static_cast<int>(pl.integer("realtime_priority", c.pipeline.realtime_priority, 0, 99));

  auto& su = s.at("surface");
  c.surface.skinning = su.choice("skinning", c.surface.skinning, {"lbs", "dqs"});
  c.surface.exaggeration = su.choice("exaggeration", c.surface.exaggeration, {"none", "cage"});
  {
    auto src = su.section("source");
    auto& s = c.surface.source;
    s.backend = src.choice("backend", s.backend, {"none", "surface-playback"});
    s.folder = src.string("folder", s.folder);
    s.rate_hz = src.number("rate_hz", s.rate_hz, 0.0, 1000.0);
    s.loop = src.boolean("loop", s.loop);
    s.metres_per_unit = src.number("metres_per_unit", s.metres_per_unit, 1e-6, 1e6);
    if (s.backend == "surface-playback" && s.folder.empty())
      src.fail("folder", "surface-playback needs the folder of OBJ/PLY frames");
    std::error_code ec;
    if (!base_dir.empty() && !s.folder.empty() &&
        !std::filesystem::is_directory(c.resolve(s.folder), ec))
      src.fail("folder", "no such folder: " + c.resolve(s.folder).string());
  }
  c.surface.cage_resolution =
      static_cast<int>(su.integer("cage_resolution", c.surface.cage_resolution, 8, 96));

  auto& r = s.at("render");
  c.render.width = static_cast<int>(r.integer("width", c.render.width, 64, 3840));
  c.render.height = static_cast<int>(r.integer("height", c.render.height, 64, 2160));
  c.render.fps = r.number("fps", c.render.fps, 1.0, 120.0);
  c.render.jpeg_quality =
      static_cast<int>(r.integer("jpeg_quality", c.render.jpeg_quality, 10, 100));
  c.render.view = r.string("view", c.render.view);
  if (c.render.view != "front" && !camera_names.count(c.render.view)) {
    std::string known = "front";
    for (const auto& cam : c.cameras) known += ", " + cam.name;
    r.fail("view", "'" + c.render.view + "' is neither front nor a camera's name (" + known + ")");
  }

  auto& mo = s.at("monitor");
  c.monitor.enabled = mo.boolean("enabled", c.monitor.enabled);
  c.monitor.bind = mo.string("bind", c.monitor.bind);
  c.monitor.port = static_cast<int>(mo.integer("port", c.monitor.port, 0, 65535));
  c.monitor.token_file = mo.string("token_file", c.monitor.token_file);
  c.monitor.max_clients =
      static_cast<int>(mo.integer("max_clients", c.monitor.max_clients, 1, 256));
  c.monitor.client_buffer_frames =
      static_cast<int>(mo.integer("client_buffer_frames", c.monitor.client_buffer_frames, 1, 64));
  c.monitor.max_request_bytes = static_cast<std::size_t>(mo.integer(
      "max_request_bytes", static_cast<std::int64_t>(c.monitor.max_request_bytes), 256, 1 << 20));
  c.monitor.allowed_hosts = mo.string_list("allowed_hosts", c.monitor.allowed_hosts, 0, 64);
  for (const auto& h : c.monitor.allowed_hosts) {
    if (h.empty() || h.find_first_of(" \t/") != std::string::npos)
      mo.fail("allowed_hosts", "'" + h + "' is not a host name or address");
  }

  auto& o = s.at("osc");
  c.osc.enabled = o.boolean("enabled", c.osc.enabled);
  c.osc.host = o.string("host", c.osc.host);
  c.osc.port = static_cast<int>(o.integer("port", c.osc.port, 1, 65535));
  c.osc.prefix = o.string("prefix", c.osc.prefix);
  if (c.osc.prefix.empty() || c.osc.prefix[0] != '/' || c.osc.prefix.find(' ') != std::string::npos)
    o.fail("prefix", "must start with '/' and contain no spaces");

  auto& v = s.at("vmc");
  c.vmc.enabled = v.boolean("enabled", c.vmc.enabled);
  c.vmc.host = v.string("host", c.vmc.host);
  c.vmc.port = static_cast<int>(v.integer("port", c.vmc.port, 1, 65535));

  c.stretch.edits = s.at("stretch").string("edits", c.stretch.edits);

  auto& rc = s.at("recorder");
  c.recorder.directory = rc.string("directory", c.recorder.directory);
  c.recorder.autostart = rc.boolean("autostart", c.recorder.autostart);
  c.recorder.take_name = rc.string("take_name", c.recorder.take_name);
  if (!c.recorder.take_name.empty() && !is_safe_take_name(c.recorder.take_name))
    rc.fail("take_name", "'" + c.recorder.take_name +
                             "': take names are 1-64 characters of [A-Za-z0-9._-], not starting "
                             "with '.'");
  c.recorder.video = rc.choice("video", c.recorder.video, {"avi", "png", "none"});
  c.recorder.markers = rc.boolean("markers", c.recorder.markers);
  c.recorder.flush_interval_ms =
      static_cast<int>(rc.integer("flush_interval_ms", c.recorder.flush_interval_ms, 10, 10000));
  c.recorder.max_seconds = rc.number("max_seconds", c.recorder.max_seconds, 1.0, 86400.0);

  auto& d = s.at("daemon");
  c.state_directory = d.string("state_directory", c.state_directory);
  c.cache_directory = d.string("cache_directory", c.cache_directory);
  if (!c.cache_directory.empty() && !base_dir.empty())
    c.cache_directory = c.resolve(c.cache_directory).string();
  c.log_level = d.string("log_level", c.log_level);
  if (std::string err; !log::check_levels(c.log_level, &err)) d.fail("log_level", err);
  // Relative to the configuration's folder, as every path key (the embedded default has none).
  if (!c.state_directory.empty() && !base_dir.empty())
    c.state_directory = c.resolve(c.state_directory).string();

  read_live_params(s, c.params);

  for (auto& [name, sec] : s) sec.finish();
  top.finish();
  return c;
}

DaemonConfig load_config(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ConfigError(file.string(), 0, "", "cannot open the configuration file");
  // A configuration is small; refuse anything that is clearly not one.
  constexpr std::uintmax_t kMaxBytes = 1 << 20;
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (!ec && size > kMaxBytes) {
    throw ConfigError(file.string(), 0, "", "file is larger than 1 MiB; not a configuration");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_config(ss.str(), file.string(), nullptr,
                      std::filesystem::absolute(file).parent_path());
}

DaemonConfig default_config() {
  // The embedded default names no files; its relative paths (none) would resolve in the
  // working directory.
  DaemonConfig c = parse_config(embedded_sim_stage_yaml(), "<embedded sim-stage.yaml>");
  c.base_dir = std::filesystem::current_path();
  return c;
}

}  // namespace toonstage::host

namespace toonstage::host {

std::vector<std::pair<std::string, std::string>> restart_values(const DaemonConfig& c) {
  std::vector<std::pair<std::string, std::string>> v;
  auto add = [&v](const std::string& key, const nlohmann::json& value) {
    v.emplace_back(key, value.dump());
  };
  add("stage.name", c.stage_name);
  add("daemon.state_directory", c.state_directory);
  add("daemon.log_level", c.log_level);
  const auto& m = c.markers;
  add("markers.backend", m.backend);
  add("markers.device", m.device);
  add("markers.file", m.file);
  add("markers.marker_set", m.marker_set);
  add("markers.rate_hz", m.rate_hz);
  add("markers.loop", m.loop);
  add("markers.noise_mm", m.noise_mm);
  add("markers.dropout", m.dropout);
  add("markers.up_axis", m.up_axis);
  add("markers.faults.unplug_every_s", m.faults.unplug_every_s);
  add("markers.faults.unplug_s", m.faults.unplug_s);
  add("markers.faults.corrupt_ratio", m.faults.corrupt_ratio);
  add("markers.faults.drop_ratio", m.faults.drop_ratio);
  add("markers.faults.clock_drift_ppm", m.faults.clock_drift_ppm);
  add("markers.faults.absent_s", m.faults.absent_s);
  add("markers.faults.long_unplug_every_s", m.faults.long_unplug_every_s);
  add("markers.faults.long_unplug_s", m.faults.long_unplug_s);
  add("cameras", c.cameras.size());
  for (std::size_t i = 0; i < c.cameras.size(); ++i) {
    const auto& k = c.cameras[i];
    const std::string p = "cameras[" + std::to_string(i) + "].";
    add(p + "name", k.name);
    add(p + "backend", k.backend);
    add(p + "device", k.device);
    add(p + "calibration", k.calibration);
    add(p + "width", k.width);
    add(p + "height", k.height);
    add(p + "fps", k.fps);
    add(p + "pixel_format", k.pixel_format);
    add(p + "triggered", k.triggered);
    add(p + "faults.stall_at_s", k.stall_at_s);
    add(p + "faults.stall_s", k.stall_s);
  }
  add("sync.backend", c.sync.backend);
  add("sync.chip", c.sync.chip);
  add("sync.line", c.sync.line);
  add("sync.rate_hz", c.sync.rate_hz);
  add("performer.seconds", c.performer.seconds);
  add("performer.seed", c.performer.seed);
  add("performer.subdivisions", c.performer.subdivisions);
  add("performer.step_m", c.performer.step_m);
  add("performer.step_interval_s", c.performer.step_interval_s);
  add("daemon.cache_directory", c.cache_directory);
  const auto& k = c.character;
  add("character.file", k.file);
  nlohmann::json inline_map = nlohmann::json::object();
  for (const auto& p : k.joint_map_inline) inline_map[p.from] = p.to;
  add("character.joint_map", k.joint_map.empty() ? inline_map : nlohmann::json(k.joint_map));
  add("character.scale", k.scale);
  add("character.up_axis", k.up_axis);
  add("character.facing", k.facing);
  add("character.group", k.group);
  add("character.heat", k.heat);
  add("character.cage", k.cage);
  add("pipeline.queue_depth", c.pipeline.queue_depth);
  add("pipeline.max_skew_ms", c.pipeline.max_skew_ms);
  add("pipeline.watchdog_stall_s", c.pipeline.watchdog_stall_s);
  add("pipeline.realtime_priority", c.pipeline.realtime_priority);
  add("surface.skinning", c.surface.skinning);
  add("surface.exaggeration", c.surface.exaggeration);
  add("surface.source.backend", c.surface.source.backend);
  add("surface.source.folder", c.surface.source.folder);
  add("surface.source.rate_hz", c.surface.source.rate_hz);
  add("surface.source.loop", c.surface.source.loop);
  add("surface.source.metres_per_unit", c.surface.source.metres_per_unit);
  add("surface.cage_resolution", c.surface.cage_resolution);
  add("render.width", c.render.width);
  add("render.height", c.render.height);
  add("render.fps", c.render.fps);
  add("render.jpeg_quality", c.render.jpeg_quality);
  add("render.view", c.render.view);
  add("monitor.enabled", c.monitor.enabled);
  add("monitor.bind", c.monitor.bind);
  add("monitor.port", c.monitor.port);
  add("monitor.token_file", c.monitor.token_file);
  add("monitor.max_clients", c.monitor.max_clients);
  add("monitor.client_buffer_frames", c.monitor.client_buffer_frames);
  add("monitor.max_request_bytes", c.monitor.max_request_bytes);
  add("monitor.allowed_hosts", c.monitor.allowed_hosts);
  add("osc.enabled", c.osc.enabled);
  add("osc.host", c.osc.host);
  add("osc.port", c.osc.port);
  add("osc.prefix", c.osc.prefix);
  add("vmc.enabled", c.vmc.enabled);
  add("vmc.host", c.vmc.host);
  add("vmc.port", c.vmc.port);
  add("stretch.edits", c.stretch.edits);
  const auto& r = c.recorder;
  add("recorder.directory", r.directory);
  add("recorder.autostart", r.autostart);
  add("recorder.take_name", r.take_name);
  add("recorder.video", r.video);
  add("recorder.markers", r.markers);
  add("recorder.flush_interval_ms", r.flush_interval_ms);
  add("recorder.max_seconds", r.max_seconds);
  return v;
}

std::vector<std::string> keys_needing_restart(const DaemonConfig& running,
                                              const DaemonConfig& next) {
  const auto a = restart_values(running), b = restart_values(next);
  std::map<std::string, std::string> before(a.begin(), a.end());
  std::vector<std::string> out;
  const bool same_cameras = running.cameras.size() == next.cameras.size();
  for (const auto& [key, value] : b) {
    if (!same_cameras && key.rfind("cameras[", 0) == 0) continue;  // "cameras" says it
    auto it = before.find(key);
    if (it == before.end() || it->second != value) out.push_back(key);
  }
  return out;
}

}  // namespace toonstage::host

namespace toonstage::host {
nlohmann::json live_params_document(const LiveParams& p) {
  nlohmann::json schema = nlohmann::json::array();
  for (const auto& s : live_param_specs()) {
    nlohmann::json e{{"key", s.key}, {"type", s.type}, {"help", s.help}};
    if (std::string(s.type) != "boolean") {
      e["min"] = s.min;
      e["max"] = s.max;
    }
    if (std::string(s.type) == "choice") e["choices"] = split_choices(s.choices);
    schema.push_back(std::move(e));
  }
  return {{"params", to_json(p)}, {"schema", std::move(schema)}};
}
}  // namespace toonstage::host
