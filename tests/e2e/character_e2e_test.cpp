// End-to-end: toonstaged with a character file (character: in the config) on the simulated
// stage: the MakeHuman base mesh becomes the toon figure (heat weights, then from the cache on
// the next start), and a character that cannot be used leaves the pose path running with the
// reason in /api/status and the log.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <string>

#include "tests/e2e/daemon_process.hpp"
#include "tests/support/test_data.hpp"

#include <httplib.h>  // last: its <resolv.h> macros clash with Eigen

using namespace toonstage;
using namespace toonstage::e2e;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

class StageWithCharacter {
 public:
  // `character`: the YAML of the character section's body (indented two spaces).
  StageWithCharacter(const fs::path& dir, const std::string& character) : dir_(dir) {
    const fs::path cfg = dir_ / "stage.yaml";
    std::ofstream(cfg) << "stage: {name: e2e-character}\n"
                       << "markers: {backend: hub-emulator, rate_hz: 120}\n"
                       << "cameras:\n"
                       << "  - {name: cam0, backend: sim, width: 320, height: 240, fps: 30, "
                          "triggered: true}\n"
                       << "sync: {backend: sim, rate_hz: 30}\n"
                       << "render: {width: 480, height: 270, fps: 30}\n"
                       << "monitor: {bind: 127.0.0.1, port: 0}\n"
                       << "daemon: {cache_directory: " << (dir_ / "cache").string() << "}\n"
                       << "character:\n"
                       << character;
    fs::remove(dir_ / "port");
    child_ = std::make_unique<Child>(
        std::vector<std::string>{TOONSTAGED_BIN, "--config", cfg.string(), "--state-dir",
                                 (dir_ / "state").string(), "--port-file", (dir_ / "port").string(),
                                 "--allow-root"},
        dir_ / "daemon.log");
    const std::string p = wait_for_file(dir_ / "port", 30s);
    if (!p.empty()) port_ = std::stoi(p);
  }
  ~StageWithCharacter() {
    if (child_) {
      child_->signal(SIGTERM);
      (void)child_->wait(10s);
    }
  }
  bool ready() const { return port_ > 0; }
  std::string log() const { return child_->log(); }
  nlohmann::json status() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(10, 0);
    auto r = c.Get("/api/status");
    if (!r || r->status != 200) return nullptr;
    return nlohmann::json::parse(r->body, nullptr, false);
  }
  // The status once `pred` holds (or the last one after `t`).
  template <typename P>
  nlohmann::json wait_status(P pred, std::chrono::seconds t = 30s) const {
    const auto end = std::chrono::steady_clock::now() + t;
    nlohmann::json s;
    while (std::chrono::steady_clock::now() < end) {
      s = status();
      if (s.is_object() && pred(s)) return s;
      std::this_thread::sleep_for(100ms);
    }
    return s;
  }

 private:
  fs::path dir_;
  std::unique_ptr<Child> child_;
  int port_ = 0;
};

std::uint64_t count(const nlohmann::json& s, const char* key) {
  return s.is_object() ? s.value(key, std::uint64_t{0}) : 0;
}

}  // namespace

TEST(CharacterE2E, MakeHumanIsTheToonFigureAndItsWeightsAreCached) {
  const auto mesh = test::shared_data_file("mesh/makehuman_base.obj");
  if (!mesh) GTEST_SKIP() << test::skip_reason();
  test::TempDir dir("toonstage-character-e2e");
  const std::string character = "  file: " + mesh->string() + "\n  group: body\n";
  for (const char* expected_skin : {"heat weights", "heat weights (cached)"}) {
    StageWithCharacter d(dir.path(), character);
    ASSERT_TRUE(d.ready()) << d.log();
    const auto s =
        d.wait_status([](const nlohmann::json& j) { return count(j, "toon_frames_out") >= 10; });
    ASSERT_TRUE(s.is_object()) << d.log();
    const auto& c = s["character"];
    EXPECT_EQ(c.value("state", ""), "ready") << c.dump();
    EXPECT_EQ(c.value("source", ""), "file");
    EXPECT_EQ(c.value("skin", ""), expected_skin) << c.dump();
    EXPECT_EQ(c.value("vertices", 0), 13380);
    EXPECT_EQ(c.value("joints_driven", 0), 31);
    EXPECT_GE(count(s, "toon_frames_out"), 10u) << d.log();
    EXPECT_GT(count(s, "poses_out"), 0u);
    EXPECT_NE(d.log().find("character"), std::string::npos);
  }
}

TEST(CharacterE2E, ACharacterThatCannotBeUsedLeavesThePosePathRunning) {
  test::TempDir dir("toonstage-character-e2e");
  const fs::path points = dir.path() / "points.obj";
  std::ofstream(points) << "v 0 0 0\nv 1 0 0\nv 0 1 0\n";  // vertices, no faces
  StageWithCharacter d(dir.path(), "  file: " + points.string() + "\n");
  ASSERT_TRUE(d.ready()) << d.log();
  const auto s =
      d.wait_status([](const nlohmann::json& j) { return count(j, "poses_out") >= 240; });
  ASSERT_TRUE(s.is_object()) << d.log();
  EXPECT_GE(count(s, "poses_out"), 240u) << d.log();
  EXPECT_EQ(count(s, "toon_frames_out"), 0u);
  const auto& c = s["character"];
  EXPECT_EQ(c.value("state", ""), "off") << c.dump();
  const std::string error = c.value("error", "");
  EXPECT_NE(error.find("points.obj"), std::string::npos) << error;
  EXPECT_NE(error.find("no faces"), std::string::npos) << error;
  EXPECT_NE(d.log().find("no toon figure"), std::string::npos) << d.log();
}

TEST(CharacterE2E, AnUnknownNameInTheJointMapIsReported) {
  const auto mesh = test::shared_data_file("mesh/makehuman_base.obj");
  if (!mesh) GTEST_SKIP() << test::skip_reason();
  test::TempDir dir("toonstage-character-e2e");
  StageWithCharacter d(
      dir.path(), "  file: " + mesh->string() + "\n  group: body\n  joint_map: {Hips: pelvis}\n");
  ASSERT_TRUE(d.ready()) << d.log();
  const auto s =
      d.wait_status([](const nlohmann::json& j) { return count(j, "poses_out") >= 120; });
  ASSERT_TRUE(s.is_object()) << d.log();
  EXPECT_GE(count(s, "poses_out"), 120u);
  const auto& c = s["character"];
  EXPECT_EQ(c.value("state", ""), "off") << c.dump();
  const std::string error = c.value("error", "");
  EXPECT_NE(error.find("stage.yaml"), std::string::npos) << error;  // the map's file and line
  EXPECT_NE(error.find("'pelvis'"), std::string::npos) << error;
}

TEST(CharacterE2E, CheckConfigNamesTheBadCharacterKey) {
  test::TempDir dir("toonstage-character-e2e");
  struct Case {
    std::string body, expected;
  } cases[] = {
      {"  file: missing.glb\n", "key 'character.file': no such file"},
      {"  file: " + (dir.path() / "stage.yaml").string() + "\n  joint_map: [Hips, Spine]\n",
       "key 'character.joint_map': expected a string or a mapping of names, found a list"},
      {"  file: " + (dir.path() / "stage.yaml").string() + "\n  joint_map: nope.yaml\n",
       "key 'character.joint_map': no such file"},
      {"  up_axis: z\n", "key 'character.file': the character keys apply to a character file"},
      {"  file: " + (dir.path() / "stage.yaml").string() + "\n  up_axis: w\n",
       "key 'character.up_axis'"},
  };
  std::ofstream(dir.path() / "twice.yaml") << "Hips: pelvis\nSpine: pelvis\n";
  const Case bad_map{"  file: " + (dir.path() / "stage.yaml").string() +
                         "\n  joint_map: " + (dir.path() / "twice.yaml").string() + "\n",
                     "twice.yaml:2: rig joint 'pelvis' is driven by two pose joints"};
  std::vector<Case> all(std::begin(cases), std::end(cases));
  all.push_back(bad_map);
  for (const auto& c : all) {
    const fs::path cfg = dir.path() / "stage.yaml";
    std::ofstream(cfg) << "stage: {name: e2e-character}\ncharacter:\n" << c.body;
    Child child({TOONSTAGED_BIN, "--check-config", "--config", cfg.string(), "--allow-root"},
                dir.path() / "check.log");
    const auto rc = child.wait(20s);
    ASSERT_TRUE(rc.has_value());
    EXPECT_NE(*rc, 0) << c.body;
    EXPECT_NE(child.log().find(c.expected), std::string::npos) << child.log();
  }
}
