#include <gtest/gtest.h>

#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "firmware-host/daemon/config.hpp"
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
