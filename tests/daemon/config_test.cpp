#include <gtest/gtest.h>

#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "core/appearance/camera.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/daemon.hpp"
#include "firmware-host/daemon/stage_devices.hpp"
#include "tests/support/test_data.hpp"

using namespace toonstage;
using namespace toonstage::host;

namespace {

// Expects parse_config(text) to fail at `line` naming `key`, with `what` in the message.
void expect_error(const std::string& text, std::size_t line, const std::string& key,
                  const std::string& what) {
  try {
    parse_config(text, "t.yaml");
    FAIL() << "expected a ConfigError for:\n" << text;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "t.yaml");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST(Config, SimStageFileParsesAndIsTheEmbeddedDefault) {
  const auto path = test::source_dir() / "config" / "sim-stage.yaml";
  DaemonConfig c = load_config(path);
  EXPECT_EQ(c.markers.backend, "hub-emulator");
  ASSERT_EQ(c.cameras.size(), 4u);
  EXPECT_EQ(c.cameras[0].width, 640);
  EXPECT_EQ(c.sync.backend, "sim");
  EXPECT_DOUBLE_EQ(c.markers.rate_hz, 120.0);
  EXPECT_EQ(c.monitor.bind, "127.0.0.1");
  EXPECT_EQ(read_file(path), embedded_sim_stage_yaml());
  DaemonConfig d = default_config();
  EXPECT_EQ(d.cameras.size(), 4u);
}

TEST(Config, StageExampleParses) {
  DaemonConfig c = load_config(test::source_dir() / "config" / "stage-example.yaml");
  EXPECT_EQ(c.markers.backend, "usb-hub");
  EXPECT_EQ(c.sync.backend, "gpiod");
  std::set<std::string> backends;
  for (const auto& cam : c.cameras) backends.insert(cam.backend);
  EXPECT_TRUE(backends.count("aravis"));
  EXPECT_TRUE(backends.count("v4l2"));
}

// The example stage ships what it names: --check-config accepts it, and every file it points at
// exists (the calibrations load, at the camera's size).
TEST(Config, StageExampleNamesOnlyFilesThatExist) {
  const auto path = test::source_dir() / "config" / "stage-example.yaml";
  DaemonOptions o;
  o.config = path;
  o.check_only = true;
  EXPECT_EQ(run_daemon(o), 0);
  const DaemonConfig c = load_config(path);
  ASSERT_FALSE(c.markers.marker_set.empty());
  EXPECT_TRUE(std::filesystem::is_regular_file(c.resolve(c.markers.marker_set)));
  for (const auto& cam : c.cameras) {
    ASSERT_FALSE(cam.calibration.empty()) << cam.name;
    const auto file = c.resolve(cam.calibration);
    ASSERT_TRUE(std::filesystem::is_regular_file(file)) << file;
    const auto model = appearance::load_camera(file);
    EXPECT_EQ(model.width, cam.width) << file;
    EXPECT_EQ(model.height, cam.height) << file;
  }
}

TEST(Config, EmptyDocumentGivesDefaults) {
  DaemonConfig c = parse_config("", "t.yaml");
  EXPECT_EQ(c.monitor.port, 8080);
  EXPECT_DOUBLE_EQ(c.params.sigma_s, 0.05);
}

TEST(Config, UnknownKeysAreErrorsWithLine) {
  expect_error("stage:\n  name: a\n  nmae: b\n", 3, "stage.nmae", "unknown key");
  expect_error("stage:\n  name: a\nbogus: 1\n", 3, "bogus", "unknown key");
  expect_error("cameras:\n  - name: c0\n    widht: 3\n", 3, "cameras[0].widht", "unknown key");
}

TEST(Config, WrongTypesAreErrorsWithLine) {
  expect_error("filter:\n  sigma_s: fast\n", 2, "filter.sigma_s", "expected a number");
  expect_error("monitor:\n  port: 80.5\n", 2, "monitor.port", "expected an integer");
  expect_error("osc:\n  enabled: perhaps\n", 2, "osc.enabled", "expected true or false");
  expect_error("filter: 3\n", 1, "filter", "expected a mapping");
  expect_error("monitor:\n  bind: [a, b]\n", 2, "monitor.bind", "expected a string");
  expect_error("monitor:\n  allowed_hosts: [\"a b\"]\n", 2, "monitor.allowed_hosts",
               "not a host name");
  expect_error("cameras: {a: 1}\n", 1, "cameras", "expected a list");
}

TEST(Config, OutOfRangeValuesAreErrorsWithLine) {
  expect_error("\nfilter:\n  sigma_s: 7\n", 3, "filter.sigma_s", "out of range");
  expect_error("monitor:\n  port: 70000\n", 2, "monitor.port", "out of range");
  expect_error("appearance:\n  beta: -0.1\n", 2, "appearance.beta", "out of range");
  expect_error("filter:\n  sigma_s: .nan\n", 2, "filter.sigma_s", "out of range");
  expect_error("filter:\n  mode: fast\n", 2, "filter.mode", "is not one of");
  expect_error("render:\n  toon_map: ['#000000', 'blue']\n", 2, "render.toon_map", "not a #rrggbb");
}

TEST(Config, CrossFieldRules) {
  expect_error("markers:\n  backend: c3d-playback\n", 1, "markers.file", "needs a file");
  expect_error("cameras:\n  - name: a\n  - name: a\n", 3, "cameras[1].name", "duplicate");
  expect_error("osc:\n  prefix: nope\n", 2, "osc.prefix", "start with '/'");
}

// Issue 18: every documented key does what it says, or the parser refuses the value.
TEST(Config, RenderViewIsFrontOrACamerasName) {
  expect_error("render:\n  view: side\n", 2, "render.view", "neither front nor a camera");
  expect_error("cameras:\n  - name: c0\nrender:\n  view: c1\n", 4, "render.view", "c0");
  EXPECT_EQ(parse_config("cameras:\n  - name: c0\nrender:\n  view: c0\n", "t.yaml").render.view,
            "c0");
  EXPECT_EQ(parse_config("render:\n  view: front\n", "t.yaml").render.view, "front");
}

TEST(Config, LogLevelAndTakeNameAreCheckedWhenParsed) {
  expect_error("daemon:\n  log_level: loud\n", 2, "daemon.log_level", "unknown log level 'loud'");
  expect_error("daemon:\n  log_level: info,pipeline=chatty\n", 2, "daemon.log_level", "chatty");
  EXPECT_EQ(parse_config("daemon:\n  log_level: warn,pipeline=debug\n", "t.yaml").log_level,
            "warn,pipeline=debug");
  expect_error("recorder:\n  take_name: ../escape\n", 2, "recorder.take_name", "take names");
  expect_error("recorder:\n  take_name: .hidden\n", 2, "recorder.take_name", "take names");
  EXPECT_EQ(parse_config("recorder:\n  take_name: scene-1.a\n", "t.yaml").recorder.take_name,
            "scene-1.a");
}

TEST(Config, FaultKeysOnlyWithTheEmulator) {
  expect_error("markers:\n  backend: usb-hub\n  faults:\n    unplug_s: 2\n", 4,
               "markers.faults.unplug_s", "needs backend hub-emulator");
  EXPECT_DOUBLE_EQ(
      parse_config("markers:\n  faults:\n    unplug_s: 2\n", "t.yaml").markers.faults.unplug_s,
      2.0);
  expect_error("markers:\n  backend: usb-hub\n  faults:\n    long_unplug_s: 9\n", 4,
               "markers.faults.long_unplug_s", "needs backend hub-emulator");
  expect_error("markers:\n  backend: usb-hub\n  faults:\n    absent_s: 3\n", 3, "markers.faults",
               "needs backend hub-emulator");
  const auto f = parse_config(
                     "markers:\n  faults:\n    absent_s: 3\n    long_unplug_every_s: 60\n    "
                     "long_unplug_s: 9\n",
                     "t.yaml")
                     .markers.faults;
  EXPECT_DOUBLE_EQ(f.absent_s, 3.0);
  EXPECT_DOUBLE_EQ(f.long_unplug_every_s, 60.0);
  EXPECT_DOUBLE_EQ(f.long_unplug_s, 9.0);
}

TEST(Config, SimCamerasOnlyTakeTheFormatsTheyProduce) {
  expect_error("cameras:\n  - name: a\n    pixel_format: yuyv\n", 3, "cameras[0].pixel_format",
               "bgr8 or gray8 only");
  expect_error("cameras:\n  - name: a\n    backend: sim\n    pixel_format: mjpeg\n", 4,
               "cameras[0].pixel_format", "bgr8 or gray8 only");
  EXPECT_EQ(parse_config("cameras:\n  - name: a\n    pixel_format: gray8\n", "t.yaml")
                .cameras[0]
                .pixel_format,
            "gray8");
  EXPECT_EQ(parse_config("cameras:\n  - {name: a, backend: v4l2, device: /dev/video0, "
                         "pixel_format: yuyv}\n",
                         "t.yaml")
                .cameras[0]
                .pixel_format,
            "yuyv");
}

TEST(Config, RelativePathsResolveAgainstTheFilesFolder) {
  test::TempDir dir("cfgpaths");
  const auto cfg = dir.path() / "stage.yaml";
  std::ofstream(cfg) << "daemon:\n  state_directory: state\n";
  const DaemonConfig c = load_config(cfg);
  EXPECT_EQ(std::filesystem::path(c.state_directory),
            std::filesystem::absolute(dir.path()) / "state");
  // The daemon's state folder is that one whatever the working directory.
  EXPECT_EQ(resolve_state_directory(std::nullopt, c.state_directory),
            std::filesystem::absolute(dir.path()) / "state");
  std::ofstream(cfg) << "daemon:\n  state_directory: /abs/state\n";
  EXPECT_EQ(load_config(cfg).state_directory, "/abs/state");
}

TEST(Config, NamedInputFilesMustExist) {
  test::TempDir dir("cfgfiles");
  const auto cfg = dir.path() / "stage.yaml";
  std::ofstream(cfg) << "markers:\n  marker_set: sets/nope.yaml\n";
  try {
    load_config(cfg);
    FAIL() << "a missing marker set was accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "markers.marker_set");
    EXPECT_EQ(e.line(), 2u);
    EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos) << e.what();
  }
  std::ofstream(cfg) << "cameras:\n  - name: a\n    calibration: calib/a.yaml\n";
  EXPECT_THROW(load_config(cfg), ConfigError);
  std::filesystem::create_directories(dir.path() / "calib");
  std::ofstream(dir.path() / "calib" / "a.yaml") << "%YAML:1.0\n";
  EXPECT_EQ(load_config(cfg).cameras.size(), 1u);
}

// --check-config refuses what a start would refuse (the same parser), naming the key.
TEST(Config, CheckConfigRefusesWhatAStartRefuses) {
  test::TempDir dir("checkcfg");
  auto check = [&](const std::string& yaml) {
    const auto cfg = dir.path() / "c.yaml";
    std::ofstream(cfg) << yaml;
    DaemonOptions o;
    o.config = cfg;
    o.check_only = true;
    return run_daemon(o);
  };
  EXPECT_EQ(check("stage:\n  name: ok\n"), 0);
  EXPECT_EQ(check("daemon:\n  log_level: loud\n"), 2);
  EXPECT_EQ(check("recorder:\n  take_name: ../x\n"), 2);
  EXPECT_EQ(check("render:\n  view: nowhere\n"), 2);
}

TEST(ConfigReload, NamesTheKeysThatNeedARestart) {
  const std::string base =
      "cameras:\n  - {name: c0, fps: 30}\nrender: {width: 640}\nfilter: {sigma_s: 0.05}\n";
  const DaemonConfig running = parse_config(base, "t.yaml");
  EXPECT_TRUE(keys_needing_restart(running, parse_config(base, "t.yaml")).empty());
  // Live keys apply: nothing to report.
  EXPECT_TRUE(keys_needing_restart(
                  running, parse_config("cameras:\n  - {name: c0, fps: 30}\nrender: {width: 640, "
                                        "outline: false}\nfilter: {sigma_s: 0.08}\n",
                                        "t.yaml"))
                  .empty());
  const auto changed = keys_needing_restart(
      running, parse_config("cameras:\n  - {name: c0, fps: 25}\nrender: {width: 800}\nfilter: "
                            "{sigma_s: 0.08}\nmonitor: {port: 9090}\n",
                            "t.yaml"));
  EXPECT_EQ(changed, (std::vector<std::string>{"cameras[0].fps", "render.width", "monitor.port"}));
  EXPECT_EQ(keys_needing_restart(
                running, parse_config(base + "monitor: {allowed_hosts: [stage.lan]}\n", "t.yaml")),
            (std::vector<std::string>{"monitor.allowed_hosts"}));
  EXPECT_EQ(keys_needing_restart(running,
                                 parse_config("cameras:\n  - {name: c0}\n  - {name: c1}\nrender: "
                                              "{width: 640}\n",
                                              "t.yaml")),
            (std::vector<std::string>{"cameras"}));
}

// Every key the parser reads that is not live is compared on reload (a key added to the schema
// and forgotten there would silently never warn).
TEST(ConfigReload, EveryRestartKeyIsCompared) {
  std::vector<KeyRecord> keys;
  parse_config(embedded_sim_stage_yaml(), "sim", &keys);
  std::set<std::string> live, schema, compared;
  for (const auto& s : live_param_specs()) live.insert(s.key);
  for (const auto& k : keys)
    if (k.type != "section" && k.type != "list" && !live.count(k.key)) schema.insert(k.key);
  for (const auto& [key, value] : restart_values(default_config())) {
    compared.insert(std::regex_replace(key, std::regex(R"(\[[0-9]+\])"), "[]"));
  }
  compared.erase("cameras");  // the count
  EXPECT_EQ(compared, schema);
}

// performer.seed and performer.subdivisions reach the devices that pose the performer (the hub
// emulator's markers, the sim cameras' renders) and the pipeline's template (performer_options).
TEST(StageDevices, PerformerKeysReachTheMarkersTheCamerasAndTheTemplate) {
  const DaemonConfig c = parse_config(
      "performer: {seed: 7, subdivisions: 0, seconds: 12}\ncameras:\n  - {name: a}\n", "t.yaml");
  EXPECT_EQ(performer_options(c).target_vertices, 1500);
  const auto m = marker_spec(c);
  EXPECT_EQ(m.performer_seed, 7u);
  EXPECT_DOUBLE_EQ(m.performer_seconds, 12.0);
  const auto cam = camera_spec(c, 0);
  EXPECT_EQ(cam.performer_seed, 7u);
  EXPECT_EQ(cam.performer.target_vertices, 1500);
  EXPECT_FALSE(marker_spec(parse_config("markers: {loop: false}\n", "t.yaml")).loop);
  EXPECT_EQ(performer_options(default_config()).target_vertices,
            sim::PerformerOptions{}.target_vertices);
}

TEST(Config, SyntaxErrorNamesLine) {
  try {
    parse_config("stage:\n  name: [unclosed\n", "t.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_GE(e.line(), 2u);
    EXPECT_NE(std::string(e.what()).find("YAML syntax"), std::string::npos);
  }
}

TEST(Config, MissingFileIsAnError) {
  EXPECT_THROW(load_config("/nonexistent/x.yaml"), ConfigError);
}

TEST(LiveParams, JsonPatchValidatesAndBumpsVersion) {
  LiveParams p;
  std::string err;
  ASSERT_TRUE(
      apply_json(nlohmann::json{{"filter.sigma_s", 0.08}, {"filter.mode", "live"}}, p, &err))
      << err;
  EXPECT_DOUBLE_EQ(p.sigma_s, 0.08);
  EXPECT_EQ(p.filter_mode, "live");
  EXPECT_EQ(p.version, 1u);
  const LiveParams before = p;
  EXPECT_FALSE(apply_json(nlohmann::json{{"filter.sigma_s", 9.0}}, p, &err));
  EXPECT_NE(err.find("filter.sigma_s"), std::string::npos);
  EXPECT_FALSE(apply_json(nlohmann::json{{"nope", 1}}, p, &err));
  EXPECT_NE(err.find("unknown"), std::string::npos);
  EXPECT_FALSE(apply_json(nlohmann::json{{"render.outline", 1}}, p, &err));
  EXPECT_FALSE(apply_json(nlohmann::json{{"appearance.iterations", 2.5}}, p, &err));
  EXPECT_FALSE(apply_json(nlohmann::json{{"render.toon_map", {"#00"}}}, p, &err));
  EXPECT_FALSE(apply_json(nlohmann::json::array(), p, &err));
  // A rejected patch changes nothing, not even the keys before the bad one.
  EXPECT_FALSE(apply_json(nlohmann::json{{"appearance.beta", 0.9}, {"appearance.mu", 5}}, p, &err));
  EXPECT_TRUE(p == before);
  EXPECT_EQ(p.version, before.version);
}

TEST(LiveParams, JsonRoundTrip) {
  LiveParams p;
  p.beta = 0.75;
  p.toon_map = {"#000000", "#ffffff"};
  LiveParams q;
  std::string err;
  auto j = to_json(p);
  j.erase("version");
  ASSERT_TRUE(apply_json(j, q, &err)) << err;
  EXPECT_TRUE(p == q);
}

// Every key the parser reads is documented in docs/configuration.md, and every documented key
// exists (the docs and the schema cannot drift apart).
TEST(ConfigDocs, EveryKeyIsDocumented) {
  std::vector<KeyRecord> keys;
  parse_config(embedded_sim_stage_yaml(), "sim", &keys);
  const std::string doc = read_file(test::source_dir() / "docs" / "configuration.md");
  ASSERT_FALSE(doc.empty());
  std::set<std::string> schema;
  for (const auto& k : keys) {
    if (k.type == "section" || k.type == "list") continue;
    schema.insert(k.key);
    EXPECT_NE(doc.find("`" + k.key + "`"), std::string::npos) << k.key << " is not documented";
  }
  // Table rows look like: | `monitor.port` | ...
  std::regex row(R"(^\| `([a-z_\[\]\.]+)`[^|]*\|)");
  std::istringstream lines(doc);
  std::string line;
  int rows = 0;
  while (std::getline(lines, line)) {
    std::smatch m;
    if (std::regex_search(line, m, row)) {
      ++rows;
      EXPECT_TRUE(schema.count(m[1])) << m[1] << " is documented but not a key";
    }
  }
  EXPECT_EQ(static_cast<std::size_t>(rows), schema.size());
}
