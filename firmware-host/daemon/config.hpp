#pragma once
// toonstaged's configuration: the YAML schema (every key, default and range; see
// docs/configuration.md), validated up front, and the live parameters that the API, the monitor
// page and SIGHUP can change while the pipeline runs.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/stretch/stretch_params.hpp"
#include "firmware-host/daemon/config_reader.hpp"

namespace toonstage::host {

// Parameters that take effect at the next frame boundary without a restart (paper symbols in
// brackets). One table (live_param_specs) describes them for YAML, JSON and the monitor page.
// The §3 defaults are the stylizer's own, so the daemon and `toonstage stretch` agree.
inline const stretch::StretchParams kStylizerDefaults{};
struct LiveParams {
  std::string filter_mode = filter::to_string(kStylizerDefaults.filter.mode);  // review | live
  double sigma_s = kStylizerDefaults.filter.sigma_s;                // [σ] LoG width, seconds
  double amplitude = kStylizerDefaults.filter.amplitude;            // [A] filter amplitude
  double support_sigmas = kStylizerDefaults.filter.support_sigmas;  // lookahead L = support·σ
  // [q_l] weight of the cartoon-filtered end-effector targets (0: none)
  double effector_weight = kStylizerDefaults.effectors.weight;
  // elongation along the bone per unit of the limb's speed, seconds (0: none), and its bound
  double elongation_gain = kStylizerDefaults.elongation.gain;
  double elongation_clamp = kStylizerDefaults.elongation.clamp;
  int smooth_iterations = kStylizerDefaults.smooth_iterations;  // temporal smoothing passes
  double beta = 0.35;                                           // [β] video colour vs toon map mix
  double mu = 0.6;               // [μ] diffusion–contraction damping (L = U/2: the former 0.3)
  int diffusion_iterations = 4;  // diffusion–contraction passes
  std::vector<std::string> toon_map{"#0b1030", "#1d3c9c", "#4f86f7", "#b8d4ff"};  // dark->lit
  bool outline = true;        // black silhouette outline
  std::uint64_t version = 0;  // bumped on every change (not a key)

  bool operator==(const LiveParams& o) const;
};

struct LiveParamSpec {
  const char* key;      // dotted key: same in YAML ("filter.sigma_s") and JSON
  const char* type;     // "number", "integer", "boolean", "choice", "colours"
  double min, max;      // numeric range (colours: item count)
  const char* choices;  // "a|b" for choice
  const char* help;
};
const std::vector<LiveParamSpec>& live_param_specs();

nlohmann::json to_json(const LiveParams& p);
// Applies a partial JSON object of dotted keys ({"filter.sigma_s": 0.08}) on top of `base`.
// Returns false with a message naming the offending key on an unknown key, wrong type or range.
bool apply_json(const nlohmann::json& patch, LiveParams& base, std::string* error);
// "#rrggbb" -> true.
bool is_hex_colour(const std::string& s);

struct MarkerSourceConfig {
  std::string backend = "hub-emulator";  // usb-hub | hub-emulator | c3d-playback | bvh-playback
  std::string device;                    // usb-hub: "VID:PID" or serial; "" = first found
  std::string file;                      // playback file
  std::string marker_set;                // YAML marker set; "" = built-in CMU set
  double rate_hz = 120.0;
  bool loop = true;
  double noise_mm = 0.5;         // emulator: positional noise
  double dropout = 0.0;          // emulator: probability a marker is occluded per frame
  std::string up_axis = "auto";  // auto | y | z: the source's vertical axis (auto: z for C3D)
  // Emulator fault injection (the soak): unplug/replug, corrupted and dropped packets, drift.
  struct Faults {
    double unplug_every_s = 0.0;  // 0 = never
    double unplug_s = 1.0;        // how long each unplug lasts
    double corrupt_ratio = 0.0;   // share of packets with a flipped bit (the CRC catches it)
    double drop_ratio = 0.0;      // share of packets never sent
    double clock_drift_ppm = 0.0;
    double absent_s = 0.0;             // the hub appears this long after the daemon starts
    double long_unplug_every_s = 0.0;  // a second, longer unplug period (0 = never)
    double long_unplug_s = 8.0;        // longer than a watchdog interval
  } faults;
};

struct CameraConfig {
  std::string name;
  std::string backend = "sim";  // v4l2 | aravis | sim
  std::string device;           // /dev/videoN, Aravis id, or "" for sim
  std::string calibration;      // OpenCV FileStorage YAML; "" = sim ring placement
  int width = 640;
  int height = 480;
  double fps = 30.0;
  std::string pixel_format = "bgr8";  // bgr8 | gray8 | yuyv | mjpeg
  bool triggered = false;             // exposes on the sync line's edges (else free-running)
  // sim: fault injection (the soak): no frames for stall_s from stall_at_s after start.
  double stall_at_s = 0.0;  // 0 = never
  double stall_s = 2.0;
};

struct SyncConfig {
  std::string backend = "sim";  // gpiod | sim
  std::string chip = "gpiochip0";
  int line = 17;
  double rate_hz = 30.0;
};

struct PerformerConfig {
  double seconds = 30.0;  // length of the procedural clip before it loops
  std::uint32_t seed = 1;
  int subdivisions = 1;
  // Latency test event: every step_interval_s of capture time the root toggles between its
  // motion and the motion shifted by step_m along x (0 = off). Edges at frames
  // k*round(interval*rate).
  double step_m = 0.0;
  double step_interval_s = 0.5;
};

// The template character the toon figure is (paper Fig. 4): a mesh file instead of the
// procedural performer (core/surface/character_fit.hpp).
struct CharacterConfig {
  std::string file;                // "" = the procedural performer
  std::string joint_map = "auto";  // auto | cmu | mixamo | a YAML file; "" when given inline
  std::vector<ConfigSection::NamePair> joint_map_inline;  // pose joint -> rig joint
  std::size_t joint_map_line = 0;
  double scale = 0.0;             // file units -> metres; 0 = the pose skeleton's height
  std::string up_axis = "auto";   // auto | y | z | -y | -z | x | -x
  std::string facing = "auto";    // auto | +z | -z | +x | -x
  std::string group;              // OBJ: only this group ("body" for MakeHuman)
  double heat = 1.0;              // heat-weight strength c (bare meshes)
  std::string cage = "humanoid";  // humanoid | box | a cage mesh file (surface.exaggeration: cage)
};

struct PipelineConfig {
  int queue_depth = 8;            // frames per inter-stage queue (drop-oldest beyond)
  double max_skew_ms = 20.0;      // synchroniser: camera frame vs marker frame match window
  double watchdog_stall_s = 2.0;  // stop feeding the watchdog after this long without frames
  int realtime_priority = 10;     // SCHED_FIFO of the pose path's threads; 0: none
};

struct SurfaceConfig {
  std::string skinning = "lbs";  // lbs | dqs
  // The surface's own exaggeration (§4.1): none (the figure is skinned from the stylized
  // skeleton, the LoG runs once, on the poses) or cage (the LoG on cage-handle trajectories of
  // the surface skinned from the captured, unstylized skeleton: the alternative, never stacked).
  std::string exaggeration = "none";
  // A dense captured surface (§4's input) for the toon view instead of the skinned template;
  // the cage filter then always runs on it (it is that capture's exaggeration).
  struct Source {
    std::string backend = "none";  // none | surface-playback
    std::string folder;            // surface-playback: a folder of OBJ/PLY frames
    double rate_hz = 0.0;          // 0: the folder's sequence.json
    bool loop = true;
    double metres_per_unit = 1.0;
  } source;
  int cage_resolution = 64;  // grid cells along the longest axis for harmonic coordinates
};

struct RenderConfig {
  int width = 1280;
  int height = 720;
  double fps = 30.0;
  int jpeg_quality = 75;
  std::string view = "front";  // front | camera name for an overlay
};

struct MonitorConfig {
  bool enabled = true;
  std::string bind = "127.0.0.1";
  int port = 8080;
  std::string token_file;  // "" = STATE/token (created 0640, group the daemon's, when missing)
  int max_clients = 16;
  int client_buffer_frames = 4;  // per-client queue of MJPEG frames / SSE events
  std::size_t max_request_bytes = 16384;
  // Host names/addresses the monitor answers besides its own (bind address, localhost,
  // 127.0.0.1, ::1, the hostname; with a wildcard bind, the interface addresses): 421 otherwise.
  std::vector<std::string> allowed_hosts;
};

struct OscConfig {
  bool enabled = false;
  std::string host = "127.0.0.1";
  int port = 9000;
  std::string prefix = "/toonstage";
};

// The cartoon pose to VMC receivers (VSeeFace, EVMC4U, Blender add-ons): OSC over UDP.
struct VmcConfig {
  bool enabled = false;
  std::string host = "127.0.0.1";
  int port = 39539;  // the VMC protocol's default marionette port
};

struct StretchConfig {
  std::string edits;  // an operator's edits file (core/stretch/stretch_params.hpp); "" = none
};

struct RecorderConfig {
  std::string directory;  // "" = STATE/takes
  bool autostart = false;
  std::string take_name;         // "" = take-YYYYmmdd-HHMMSS
  std::string video = "avi";     // avi | png | none
  bool markers = true;           // raw markers as C3D
  int flush_interval_ms = 1000;  // fsync period of the journal
  double max_seconds = 3600;     // a take stops itself after this long
};

struct DaemonConfig {
  std::filesystem::path file;  // where it came from ("<embedded sim-stage.yaml>" for the default)
  std::filesystem::path base_dir;  // relative paths resolve against this
  std::string stage_name = "stage";
  std::string state_directory;  // "" = $STATE_DIRECTORY or /var/lib/toonstage
  std::string cache_directory;  // "" = STATE/cache (heat weights of characters)
  std::string log_level = "info";
  MarkerSourceConfig markers;
  std::vector<CameraConfig> cameras;
  SyncConfig sync;
  PerformerConfig performer;
  CharacterConfig character;
  PipelineConfig pipeline;
  SurfaceConfig surface;
  RenderConfig render;
  MonitorConfig monitor;
  OscConfig osc;
  VmcConfig vmc;
  StretchConfig stretch;
  RecorderConfig recorder;
  LiveParams params;

  std::filesystem::path resolve(const std::string& p) const;
};

// The stylizer's parameters for these live parameters (and the edits).
stretch::StretchParams stretch_params(const LiveParams& p, std::vector<stretch::JointEdit> edits);

// Parses and validates. Throws ConfigError (file, line, key) on any problem. With a `base_dir`
// (the configuration file's folder; load_config passes it) relative paths resolve against it,
// daemon.state_directory is made absolute, and the input files it names (markers.file,
// markers.marker_set, cameras[].calibration) must exist.
DaemonConfig parse_config(const std::string& text, const std::string& file,
                          std::vector<KeyRecord>* keys = nullptr,
                          const std::filesystem::path& base_dir = {});
DaemonConfig load_config(const std::filesystem::path& file);
// The embedded default (config/sim-stage.yaml compiled in).
const std::string& embedded_sim_stage_yaml();
DaemonConfig default_config();

// The keys whose value differs between the running configuration and `next` (a re-read file)
// and that need a restart to take effect: every key except the live ones (live_param_specs),
// dotted as in the YAML (camera keys as "cameras[N].key"; a different camera count is
// "cameras"). Empty when only live keys changed. SIGHUP logs them.
std::vector<std::string> keys_needing_restart(const DaemonConfig& running,
                                              const DaemonConfig& next);
// What keys_needing_restart compares: every non-live key with its value as JSON text.
std::vector<std::pair<std::string, std::string>> restart_values(const DaemonConfig& c);

}  // namespace toonstage::host

namespace toonstage::host {
// {"params": to_json(p), "schema": [{key, type, min, max, choices, help}...]} for GET /api/params.
nlohmann::json live_params_document(const LiveParams& p);
}  // namespace toonstage::host
