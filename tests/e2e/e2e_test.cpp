// End-to-end: the real daemon on the simulated stage, with real peers (headless Chromium,
// oscdump, systemd-analyze) and the recorder's crash paths.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <functional>
#include <map>
#include <regex>

#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "tests/e2e/daemon_process.hpp"
#include "tests/support/test_data.hpp"

#include <httplib.h>  // last: its <resolv.h> macros clash with Eigen

using namespace toonstage;
using namespace toonstage::e2e;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

// The real-time checks (rates, zero drops, stop time) hold for the release build on this
// machine. Under ThreadSanitizer (5-15x slower) the same tests still look for races but skip
// them: scripts/test.sh sets TOONSTAGE_E2E_NO_TIMING=1 in its TSan step.
bool timing_checked() {
  static const bool on = std::getenv("TOONSTAGE_E2E_NO_TIMING") == nullptr;
  return on;
}

struct StageOptions {
  int osc_port = 0;  // 0: OSC off
  int render_width = 640, render_height = 360;
  std::string extra;  // appended YAML (top-level sections not used above)
  std::string markers = "{backend: hub-emulator, rate_hz: 120}";
  bool cameras = true;
  int client_buffer_frames = 0;  // 0: the default
  std::string render_extra;      // more keys of the render section ("view: cam1, ...")
  int camera_count = 4;          // simulated cameras cam0.. (with `cameras`)
};

std::string stage_yaml(const StageOptions& o) {
  std::ostringstream y;
  y << "stage: {name: e2e}\n"
    << "markers: " << o.markers << "\n"
    << "cameras:" << (o.cameras ? "\n" : " []\n");
  for (int i = 0; o.cameras && i < o.camera_count; ++i)
    y << "  - {name: cam" << i
      << ", backend: sim, width: 640, height: 480, fps: 30, triggered: true}\n";
  y << "sync: {backend: sim, rate_hz: 30}\n"
    << "render: {width: " << o.render_width << ", height: " << o.render_height << ", fps: 30"
    << (o.render_extra.empty() ? "" : ", " + o.render_extra) << "}\n"
    << "monitor: {bind: 127.0.0.1, port: 0"
    << (o.client_buffer_frames > 0
            ? ", client_buffer_frames: " + std::to_string(o.client_buffer_frames)
            : std::string())
    << "}\n";
  if (o.osc_port > 0) y << "osc: {enabled: true, host: 127.0.0.1, port: " << o.osc_port << "}\n";
  y << o.extra;
  return y.str();
}

class Daemon {
 public:
  explicit Daemon(const StageOptions& o, std::vector<std::string> extra_args = {}) {
    const fs::path cfg = dir_.path() / "stage.yaml";
    std::ofstream(cfg) << stage_yaml(o);
    std::vector<std::string> argv{TOONSTAGED_BIN,
                                  "--config",
                                  cfg.string(),
                                  "--state-dir",
                                  state().string(),
                                  "--port-file",
                                  (dir_.path() / "port").string(),
                                  "--allow-root"};
    argv.insert(argv.end(), extra_args.begin(), extra_args.end());
    child_ = std::make_unique<Child>(argv, dir_.path() / "daemon.log");
  }
  // Waits for the monitor port; false if the daemon died first.
  bool ready() {
    const std::string p = wait_for_file(dir_.path() / "port", 20s);
    if (p.empty()) return false;
    port_ = std::stoi(p);
    return true;
  }
  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  fs::path state() const { return dir_.path() / "state"; }
  fs::path dir() const { return dir_.path(); }
  Child& child() { return *child_; }
  std::string token() const {
    std::string t = slurp(state() / "token");
    while (!t.empty() && t.back() == '\n') t.pop_back();
    return t;
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_tcp_nodelay(true);
    c.set_read_timeout(10, 0);
    return c;
  }
  nlohmann::json get_json(const std::string& path) const {
    auto c = client();
    auto r = c.Get(path.c_str());
    if (!r || r->status != 200) return nullptr;
    return nlohmann::json::parse(r->body, nullptr, false);
  }
  // Reads the SSE stream, calling `more(event, data)` for each `pose` and `toon` event until it
  // returns false (or the stream stays silent for `timeout_s`).
  void read_events(const std::function<bool(const std::string&, nlohmann::json&)>& more,
                   int timeout_s = 30) const {
    auto c = client();
    c.set_read_timeout(timeout_s, 0);
    std::string buffer;
    // With the token: these consumers need every event, so they get the real-time SSE writer
    // (an unauthenticated stream is served by a normal thread, which on a loaded 2-core box can
    // fall more than client_buffer_frames behind and lose the oldest).
    const httplib::Headers auth{{"Authorization", "Bearer " + token()}};
    c.Get("/events", auth, [&](const char* data, std::size_t n) {
      buffer.append(data, n);
      std::size_t end;
      while ((end = buffer.find("\n\n")) != std::string::npos) {
        const std::string ev = buffer.substr(0, end);
        buffer.erase(0, end + 2);
        for (const char* kind : {"pose", "toon"}) {
          const std::string head = std::string("event: ") + kind + "\ndata: ";
          if (ev.rfind(head, 0) != 0) continue;
          auto j = nlohmann::json::parse(ev.substr(head.size()), nullptr, false);
          if (j.is_object() && !more(kind, j)) return false;
        }
      }
      return true;
    });
  }
  // The next `count` toon frames from /stream.mjpeg, decoded (fewer after `timeout_s`).
  std::vector<cv::Mat> toon_frames(std::size_t count, int timeout_s = 20) const {
    auto c = client();
    c.set_read_timeout(timeout_s, 0);
    std::string buffer;
    std::vector<cv::Mat> out;
    c.Get("/stream.mjpeg", [&](const char* data, std::size_t n) {
      buffer.append(data, n);
      while (true) {
        const std::size_t soi = buffer.find("\xff\xd8");
        if (soi == std::string::npos) return true;
        const std::size_t eoi = buffer.find("\xff\xd9", soi + 2);
        if (eoi == std::string::npos) return true;
        const std::vector<unsigned char> jpeg(
            buffer.begin() + static_cast<std::ptrdiff_t>(soi),
            buffer.begin() + static_cast<std::ptrdiff_t>(eoi + 2));
        buffer.erase(0, eoi + 2);
        out.push_back(cv::imdecode(jpeg, cv::IMREAD_COLOR));
        if (out.size() >= count) return false;
      }
    });
    return out;
  }
  // Waits until at least `n` poses went out.
  bool wait_poses(std::uint64_t n, std::chrono::seconds t = 20s) const {
    const auto end = std::chrono::steady_clock::now() + t;
    while (std::chrono::steady_clock::now() < end) {
      auto s = get_json("/api/status");
      if (s.is_object() && s.value("poses_out", 0ull) >= n) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

 private:
  test::TempDir dir_{"toonstage-e2e"};
  std::unique_ptr<Child> child_;
  int port_ = 0;
};

// A systemd-style NOTIFY_SOCKET listener (a datagram socket in a temporary folder) for the
// daemon's sd_notify messages.
class NotifyListener {
 public:
  NotifyListener() {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path().c_str());
    bound_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~NotifyListener() {
    if (fd_ >= 0) ::close(fd_);
  }
  NotifyListener(const NotifyListener&) = delete;
  NotifyListener& operator=(const NotifyListener&) = delete;
  bool ok() const { return bound_; }
  fs::path path() const { return dir_.path() / "notify.sock"; }
  // The next datagram, or "" when none is waiting.
  std::string receive() const {
    char buf[512];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  }

 private:
  test::TempDir dir_{"notify"};
  int fd_ = -1;
  bool bound_ = false;
};

// Headless Chromium screenshot of `url`; the decoded image (empty on failure).
cv::Mat screenshot(const std::string& url, const fs::path& out, int timeout_ms = 5000) {
  // Chromium's exit status is not reliable with a never-ending MJPEG stream on the page (it may
  // report a failure after writing the file), so the file decides; one retry for a slow start.
  for (int attempt = 0; attempt < 2; ++attempt) {
    test::TempDir profile("chromium-profile");
    std::error_code ec;
    fs::remove(out, ec);
    const std::string cmd =
        "chromium --headless --no-sandbox --disable-gpu "
        "--disable-background-networking --no-first-run --hide-scrollbars "
        "--user-data-dir=" +
        profile.path().string() +
        " --window-size=1400,900 --timeout=" + std::to_string(timeout_ms) +
        " --screenshot=" + out.string() + " " + url + " >/dev/null 2>&1";
    (void)std::system(cmd.c_str());
    cv::Mat img = cv::imread(out.string(), cv::IMREAD_COLOR);
    if (!img.empty()) return img;
  }
  return {};
}

bool have(const char* tool) {
  return std::system((std::string("command -v ") + tool + " >/dev/null 2>&1").c_str()) == 0;
}

}  // namespace

TEST(E2E, BrowserShowsToonFigureAndTheSkeletonAdvances) {
  if (!have("chromium")) GTEST_SKIP() << "chromium is not installed";
  Daemon d({});
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(60)) << d.child().log();
  // On a loaded machine Chromium may take its screenshot before the first pose event arrived;
  // such a shot (no skeleton at all) is taken again.
  auto has_skeleton = [](const cv::Mat& img) {
    int n = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = img.cols * 45 / 100; x < img.cols; ++x) {
        const auto p = img.at<cv::Vec3b>(y, x);
        n += (p[2] > 200 && p[1] > 170 && p[1] < 235 && p[0] > 60 && p[0] < 140) ? 1 : 0;
      }
    return n > 50;
  };
  auto shot = [&](const char* name) {
    cv::Mat img;
    for (int i = 0; i < 3 && (img.empty() || !has_skeleton(img)); ++i)
      img = screenshot(d.url() + "/", d.dir() / name, 5000 * (i + 1));
    return img;
  };
  const cv::Mat a = shot("a.png");
  std::this_thread::sleep_for(400ms);
  const cv::Mat b = shot("b.png");
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  // The toon view (left part of the page): white background, the figure in the toon map's blues
  // with black outlines. Count strongly blue pixels and near-black ones inside the white frame.
  auto count = [](const cv::Mat& img, cv::Rect roi, auto pred) {
    int n = 0;
    for (int y = roi.y; y < roi.y + roi.height; ++y)
      for (int x = roi.x; x < roi.x + roi.width; ++x) n += pred(img.at<cv::Vec3b>(y, x)) ? 1 : 0;
    return n;
  };
  const cv::Rect toon_roi(0, 30, a.cols * 45 / 100, std::min(a.rows - 30, 420));
  const int white =
      count(a, toon_roi, [](cv::Vec3b p) { return p[0] > 240 && p[1] > 240 && p[2] > 240; });
  const int blue = count(a, toon_roi, [](cv::Vec3b p) { return p[0] > p[2] + 60 && p[0] > 120; });
  EXPECT_GT(white, 40000) << "no toon frame (white background) in the screenshot";
  EXPECT_GT(blue, 300) << "no toon-shaded figure in the toon view";
  // The skeleton canvas: yellow joint dots (#ffd166) on a dark background; they move.
  auto joints = [&](const cv::Mat& img) {
    std::vector<cv::Point> pts;
    for (int y = 0; y < img.rows; ++y)
      for (int x = img.cols * 45 / 100; x < img.cols; ++x) {
        const auto p = img.at<cv::Vec3b>(y, x);
        if (p[2] > 200 && p[1] > 170 && p[1] < 235 && p[0] > 60 && p[0] < 140)
          pts.emplace_back(x, y);
      }
    return pts;
  };
  const auto ja = joints(a), jb = joints(b);
  ASSERT_GT(ja.size(), 50u) << "no skeleton drawn from /events";
  ASSERT_GT(jb.size(), 50u);
  cv::Mat ma = cv::Mat::zeros(a.size(), CV_8U), mb = cv::Mat::zeros(b.size(), CV_8U);
  for (auto p : ja) ma.at<unsigned char>(p) = 1;
  for (auto p : jb) mb.at<unsigned char>(p) = 1;
  cv::Mat diff;
  cv::bitwise_xor(ma, mb, diff);
  EXPECT_GT(cv::countNonZero(diff), 20) << "the skeleton view did not advance";
}

TEST(E2E, OscdumpReceivesPoseBundlesAtTheStageRate) {
  if (!have("oscdump")) GTEST_SKIP() << "oscdump (liblo-tools) is not installed";
  const int port = free_port(SOCK_DGRAM);
  test::TempDir dir("oscdump");
  Child dump({"/usr/bin/oscdump", std::to_string(port)}, dir.path() / "dump.txt");
  StageOptions o;
  o.osc_port = port;
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(50)) << d.child().log();
  const auto count_frames = [&] {
    const std::string s = slurp(dir.path() / "dump.txt");
    std::size_t n = 0, pos = 0;
    while ((pos = s.find("/toonstage/frame ", pos)) != std::string::npos) ++n, ++pos;
    return n;
  };
  const std::size_t n0 = count_frames();
  const auto t0 = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(2s);
  const std::size_t n1 = count_frames();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double rate = static_cast<double>(n1 - n0) / secs;
  if (timing_checked()) {
    EXPECT_NEAR(rate, 120.0, 15.0) << "bundles/s seen by oscdump";
  }
  const std::string s = slurp(dir.path() / "dump.txt");
  EXPECT_NE(s.find("/toonstage/joint/Hips/position fff"), std::string::npos);
  // Every joint's rotation is solved from the markers (a per-segment rigid fit) and goes out.
  EXPECT_NE(s.find("/toonstage/joint/Hips/rotation ffff"), std::string::npos);
  EXPECT_NE(s.find("/toonstage/joint/LeftHand/rotation ffff"), std::string::npos);
  EXPECT_NE(s.find("/toonstage/joint/RightLeg/rotation ffff"), std::string::npos);
  EXPECT_NE(s.find("/toonstage/stamps hhhhhhhh"), std::string::npos);
}

// The VMC protocol as a VMC receiver gets it, decoded by liblo's oscdump.
TEST(E2E, VmcReceiversGetTheCartoonPose) {
  if (!have("oscdump")) GTEST_SKIP() << "oscdump (liblo-tools) is not installed";
  const int port = free_port(SOCK_DGRAM);
  test::TempDir dir("vmcdump");
  Child dump({"/usr/bin/oscdump", std::to_string(port)}, dir.path() / "dump.txt");
  StageOptions o;
  o.cameras = false;
  o.extra = "vmc: {enabled: true, host: 127.0.0.1, port: " + std::to_string(port) + "}\n";
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(60)) << d.child().log();
  std::this_thread::sleep_for(300ms);
  const std::string s = slurp(dir.path() / "dump.txt");
  EXPECT_NE(s.find("/VMC/Ext/Root/Pos sfffffff \"root\""), std::string::npos) << s.substr(0, 400);
  for (const char* bone : {"Hips", "Spine", "Chest", "Neck", "Head", "LeftUpperArm", "LeftLowerArm",
                           "LeftHand", "RightUpperLeg", "RightLowerLeg", "RightFoot"})
    EXPECT_NE(s.find("/VMC/Ext/Bone/Pos sfffffff \"" + std::string(bone) + "\""), std::string::npos)
        << bone;
  EXPECT_NE(s.find("/VMC/Ext/OK i 1"), std::string::npos);
  EXPECT_NE(s.find("/VMC/Ext/T f"), std::string::npos);
  // Unit quaternions: the last four floats of a bone message.
  const std::regex bone_re(
      R"(/VMC/Ext/Bone/Pos sfffffff "LeftLowerArm" (\S+) (\S+) (\S+) (\S+) (\S+) (\S+) (\S+))");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(s, m, bone_re));
  double n2 = 0;
  for (int k = 4; k <= 7; ++k) n2 += std::stod(m[k]) * std::stod(m[k]);
  EXPECT_NEAR(n2, 1.0, 1e-4);
  const auto st = d.get_json("/api/status");
  EXPECT_GT(st["vmc"]["sent"].get<int>(), 30);
  EXPECT_GE(st["vmc"]["bones"].get<int>(), 20);
}

// SIGTERM finishes no take (a long one outlasted TimeoutStopSec: 18 s for a 60 s take): the
// daemon closes the journal with its End record and exits at once; `toonstage recover` finishes
// it into the same take a stop would have given (not marked recovered: the End record is there).
TEST(E2E, TakeStoppedBySigtermIsAValidBvh) {
  Daemon d({});
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(30)) << d.child().log();
  auto c = d.client();
  httplib::Headers auth{{"Authorization", "Bearer " + d.token()}};
  auto r = c.Post("/api/takes", auth, R"({"name":"five"})", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  std::this_thread::sleep_for(5s);
  d.child().signal(SIGTERM);
  const auto t0 = std::chrono::steady_clock::now();
  const auto rc = d.child().wait(5s);
  const double stop_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(rc.has_value()) << "still running after SIGTERM";
  EXPECT_EQ(*rc, 0) << d.child().log();
  if (timing_checked()) {
    EXPECT_LT(stop_s, 2.0) << "SIGTERM must stop within 2 s";
  }
  const fs::path take = d.state() / "takes" / "five";
  ASSERT_TRUE(fs::exists(take / "journal.tsj"));
  EXPECT_FALSE(fs::exists(take / "take.bvh")) << "SIGTERM leaves the finish to recover";
  Child rec({TOONSTAGE_BIN, "recover", take.string()}, d.dir() / "recover.log");
  const auto rrc = rec.wait(60s);
  ASSERT_TRUE(rrc.has_value());
  ASSERT_EQ(*rrc, 0) << rec.log();
  EXPECT_FALSE(fs::exists(take / "journal.tsj"));
  const auto clip = motion::read_bvh(take / "take.bvh");
  const auto meta = nlohmann::json::parse(slurp(take / "take.json"));
  EXPECT_EQ(clip.frame_count(), meta["frames"].get<int>());
  // One frame per source frame: the count matches the capture-time span at 120 Hz (±1)...
  EXPECT_NEAR(clip.frame_count(), meta["capture_span_s"].get<double>() * 120.0 + 1.0, 1.0);
  // ...and the span is the 5 s the take ran (less the frames still in the filter's lookahead).
  EXPECT_NEAR(clip.frame_count(), 600, 45);
  EXPECT_FALSE(meta["recovered"].get<bool>());
  EXPECT_TRUE(fs::exists(take / "toon.avi"));
  const auto c3d = motion::read_c3d(take / "markers.c3d");
  EXPECT_EQ(c3d.frame_count(), clip.frame_count()) << "one marker frame per pose";
  EXPECT_GT(c3d.point_count(), 20);
  // The video spans the BVH at 30 fps.
  cv::VideoCapture cap((take / "toon.avi").string(), cv::CAP_OPENCV_MJPEG);
  ASSERT_TRUE(cap.isOpened());
  EXPECT_NEAR(cap.get(cv::CAP_PROP_FRAME_COUNT), clip.frame_count() / 4.0, 1.0);
}

// POST /api/takes/stop waited for the whole finish (past the CLI's timeout for a long take) and
// GET /api/status blocked meanwhile; now the stop answers at once, status says `finishing`
// and then names the finished take.
TEST(E2E, TakeStopAnswersAtOnceAndTheTakeFinishesInTheBackground) {
  Daemon d({});
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(30)) << d.child().log();
  auto c = d.client();
  httplib::Headers auth{{"Authorization", "Bearer " + d.token()}};
  auto r = c.Post("/api/takes", auth, R"({"name":"bg"})", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  std::this_thread::sleep_for(4s);
  const auto t0 = std::chrono::steady_clock::now();
  r = c.Post("/api/takes/stop", auth, "", "application/json");
  const double stop_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(nlohmann::json::parse(r->body)["state"], "finishing") << r->body;
  if (timing_checked()) {
    EXPECT_LT(stop_ms, 500.0);
  }
  nlohmann::json st;
  for (int i = 0; i < 200; ++i) {
    st = d.get_json("/api/status");
    if (st.is_object() && st["recorder"]["state"] == "idle") break;
    std::this_thread::sleep_for(50ms);
  }
  ASSERT_TRUE(st.is_object());
  EXPECT_EQ(st["recorder"]["state"], "idle") << st["recorder"].dump();
  EXPECT_EQ(st["recorder"]["last_take"], "bg") << st["recorder"].dump();
  const fs::path take = d.state() / "takes" / "bg";
  EXPECT_TRUE(fs::exists(take / "take.json"));
  EXPECT_FALSE(fs::exists(take / "journal.tsj"));
}

// A full disk under the takes folder stops the take with a clear error; the daemon keeps
// streaming. Needs root (a 3 MB tmpfs as recorder.directory).
TEST(E2E, AFullTakesDiskStopsTheTakeAndTheStageKeepsStreaming) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to mount a small tmpfs";
  test::TempDir mnt_dir("toonstage-e2e-full");
  const fs::path mnt = mnt_dir.path() / "takes";
  fs::create_directories(mnt);
  if (std::system(("mount -t tmpfs -o size=3m tmpfs " + mnt.string()).c_str()) != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here";
  struct Unmount {
    fs::path p;
    ~Unmount() { (void)std::system(("umount " + p.string()).c_str()); }
  } unmount{mnt};
  StageOptions o;
  o.extra = "recorder: {directory: " + mnt.string() + "}\n";
  {
    Daemon d(o);
    ASSERT_TRUE(d.ready()) << d.child().log();
    ASSERT_TRUE(d.wait_poses(30)) << d.child().log();
    auto c = d.client();
    httplib::Headers auth{{"Authorization", "Bearer " + d.token()}};
    auto r = c.Post("/api/takes", auth, R"({"name":"full"})", "application/json");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 201) << r->body;
    nlohmann::json st;
    for (int i = 0; i < 600; ++i) {
      st = d.get_json("/api/status");
      if (st.is_object() && st["recorder"]["state"] == "idle" &&
          st["recorder"].contains("last_error"))
        break;
      std::this_thread::sleep_for(50ms);
    }
    ASSERT_TRUE(st.is_object());
    const auto rec = st["recorder"];
    EXPECT_FALSE(rec["recording"].get<bool>()) << rec.dump();
    EXPECT_NE(rec.value("last_error", std::string()).find("No space left on device"),
              std::string::npos)
        << rec.dump();
    const auto before = st.value("poses_out", 0ull);
    std::this_thread::sleep_for(1s);
    const auto after = d.get_json("/api/status").value("poses_out", 0ull);
    EXPECT_GT(after, before + 60) << "the stage keeps streaming";
    EXPECT_TRUE(fs::exists(mnt / "full" / "journal.tsj"));
    EXPECT_FALSE(fs::exists(mnt / "full" / "take.json"));
    d.child().signal(SIGTERM);
    const auto rc = d.child().wait(5s);
    ASSERT_TRUE(rc.has_value());
  }
}

TEST(E2E, TakeInterruptedBySigkillIsRecovered) {
  Daemon d({});
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(30)) << d.child().log();
  auto c = d.client();
  httplib::Headers auth{{"Authorization", "Bearer " + d.token()}};
  auto r = c.Post("/api/takes", auth, R"({"name":"crash"})", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  std::this_thread::sleep_for(2500ms);
  d.child().signal(SIGKILL);
  ASSERT_TRUE(d.child().wait(5s).has_value());
  const fs::path take = d.state() / "takes" / "crash";
  ASSERT_TRUE(fs::exists(take / "journal.tsj"));
  EXPECT_FALSE(fs::exists(take / "take.bvh"));
  Child rec({TOONSTAGE_BIN, "recover", (d.state() / "takes").string()}, d.dir() / "recover.log");
  const auto rc = rec.wait(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0) << rec.log();
  EXPECT_NE(rec.log().find("recovered"), std::string::npos) << rec.log();
  const auto clip = motion::read_bvh(take / "take.bvh");
  // At least what was captured up to the last second survives.
  EXPECT_GE(clip.frame_count(), 120 * 1.5);
  const auto meta = nlohmann::json::parse(slurp(take / "take.json"));
  EXPECT_TRUE(meta["recovered"].get<bool>());
}

TEST(E2E, NominalStageRunsWithZeroDrops) {
  StageOptions o;
  o.render_width = 1280;
  o.render_height = 720;
  o.osc_port = free_port();
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(120 * 4)) << d.child().log();
  const auto s = d.get_json("/api/status");
  ASSERT_TRUE(s.is_object());
  if (!timing_checked()) GTEST_SKIP() << "real-time checks off (TOONSTAGE_E2E_NO_TIMING)";
  EXPECT_EQ(s["drops"].get<int>(), 0) << s["queues"].dump();
  for (const auto& dev : s["devices"]) EXPECT_EQ(dev["drops"].get<int>(), 0) << dev.dump();
  EXPECT_GT(s["toon_frames_out"].get<int>(), 60);
  auto c = d.client();
  auto m = c.Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_NE(m->body.find("toonstage_drops_total 0\n"), std::string::npos);
  EXPECT_NE(m->body.find("toonstage_filter_lookahead_seconds 0.15"), std::string::npos);
  EXPECT_NE(m->body.find("toonstage_stage_seconds{stage=\"render\",quantile=\"0.99\"}"),
            std::string::npos);
}

TEST(E2E, RefusesRootWithoutTheFlagAndBadTokenFiles) {
  test::TempDir dir("refuse");
  if (::geteuid() == 0) {
    Child c({TOONSTAGED_BIN, "--state-dir", (dir.path() / "s").string(), "--port", "0"},
            dir.path() / "root.log");
    const auto rc = c.wait(10s);
    ASSERT_TRUE(rc.has_value());
    EXPECT_EQ(*rc, 1);
    EXPECT_NE(c.log().find("refusing to run as root"), std::string::npos) << c.log();
  }
  fs::create_directories(dir.path() / "s2");
  const auto tok = dir.path() / "s2" / "token";
  std::ofstream(tok) << "0123456789abcdef0123456789\n";
  fs::permissions(tok, fs::perms::owner_read | fs::perms::owner_write | fs::perms::others_read);
  Child c2(
      {TOONSTAGED_BIN, "--state-dir", (dir.path() / "s2").string(), "--port", "0", "--allow-root"},
      dir.path() / "tok.log");
  const auto rc2 = c2.wait(10s);
  ASSERT_TRUE(rc2.has_value());
  EXPECT_EQ(*rc2, 1);
  EXPECT_NE(c2.log().find("others must have no access"), std::string::npos) << c2.log();
}

TEST(E2E, ConfigErrorNamesFileLineAndKey) {
  test::TempDir dir("badcfg");
  const auto cfg = dir.path() / "bad.yaml";
  std::ofstream(cfg) << "stage:\n  name: x\nfilter:\n  sigma_s: 9\n";
  Child c({TOONSTAGED_BIN, "--config", cfg.string(), "--check-config"}, dir.path() / "log");
  const auto rc = c.wait(10s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 2);
  EXPECT_NE(c.log().find(cfg.string() + ":4: key 'filter.sigma_s': value 9 is out of range"),
            std::string::npos)
      << c.log();
}

TEST(E2E, SystemdUnitVerifies) {
  if (!have("systemd-analyze")) GTEST_SKIP() << "systemd-analyze is not installed";
  test::TempDir dir("unit");
  std::string unit = slurp(test::source_dir() / "systemd" / "toonstaged.service");
  ASSERT_FALSE(unit.empty());
  unit = std::regex_replace(unit, std::regex("/usr/bin/toonstaged"), TOONSTAGED_BIN);
  std::ofstream(dir.path() / "toonstaged.service") << unit;
  const std::string cmd = "systemd-analyze verify " + (dir.path() / "toonstaged.service").string() +
                          " > " + (dir.path() / "out").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << slurp(dir.path() / "out");
  EXPECT_EQ(slurp(dir.path() / "out"), "") << "warnings from systemd-analyze";
}

// One implementation of §3: a clip played through the daemon gives, frame for frame, the joints
// `toonstage stretch CLIP -o OUT.bvh` writes (both at their defaults, no filter/stretch keys).
void expect_daemon_equals_cli(const fs::path& clip_file) {
  test::TempDir dir("equivalence");
  const fs::path out = dir.path() / "out.bvh";
  Child cli({TOONSTAGE_BIN, "stretch", clip_file.string(), "-o", out.string()},
            dir.path() / "cli.log");
  const auto rc = cli.wait(120s);
  ASSERT_TRUE(rc.has_value() && *rc == 0) << cli.log();
  const motion::MotionClip clip = motion::read_bvh(clip_file);
  const motion::MotionClip want = motion::read_bvh(out);
  ASSERT_EQ(want.frame_count(), clip.frame_count());
  const Eigen::MatrixX3d rest = motion::rest_positions(clip.skeleton);
  const double height = (rest.colwise().maxCoeff() - rest.colwise().minCoeff()).maxCoeff();

  StageOptions o;
  o.markers = "{backend: bvh-playback, file: \"" + clip_file.string() + "\", loop: false}";
  o.cameras = false;
  // This client must see every pose: the largest per-client buffer (a loaded machine can hold
  // its reads back a few frames).
  o.client_buffer_frames = 64;
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  // Every pose event until the clip's last frame: the stream is read first (the clip plays from
  // the daemon's start; its first pose comes one lookahead, 150 ms, later).
  std::map<int, nlohmann::json> poses;
  d.read_events([&](const std::string& kind, nlohmann::json& j) {
    if (kind != "pose") return true;
    const int frame = j["frame"].get<int>();  // before the move (C++17 evaluates `= x` first)
    poses[frame] = std::move(j);
    return poses.size() < static_cast<std::size_t>(clip.frame_count()) &&
           !poses.count(clip.frame_count() - 1);
  });
  // The skeleton of the pose stream: the BVH's non-end joints in file order.
  const auto sk = d.get_json("/api/skeleton");
  ASSERT_TRUE(sk.is_object());
  std::vector<int> joints;
  for (int j = 0; j < clip.skeleton.size(); ++j)
    if (!clip.skeleton.joint(j).is_end_site) joints.push_back(j);
  ASSERT_EQ(sk["names"].size(), joints.size());
  for (std::size_t k = 0; k < joints.size(); ++k)
    EXPECT_EQ(sk["names"][k], clip.skeleton.joint(joints[k]).name);
  int first_missing = -1;
  for (int t = 0; t < clip.frame_count() && first_missing < 0; ++t)
    if (!poses.count(t)) first_missing = t;
  ASSERT_EQ(poses.size(), static_cast<std::size_t>(clip.frame_count()))
      << "the stream's frames: each clip frame once, 0-based; first missing " << first_missing;
  double worst = 0.0;
  int worst_frame = -1;
  for (int t = 0; t < clip.frame_count(); ++t) {
    const Eigen::MatrixX3d p = motion::joint_positions(want.skeleton, want.frame(t));
    const auto& got = poses.at(t)["joints"];
    ASSERT_EQ(got.size(), joints.size());
    ASSERT_EQ(poses.at(t)["rotations"].size(), joints.size());
    for (std::size_t k = 0; k < joints.size(); ++k)
      for (int a = 0; a < 3; ++a) {
        const double e = std::abs(got[k][a].get<double>() - p(joints[k], a));
        if (e > worst) worst = e, worst_frame = t;
      }
  }
  EXPECT_LE(worst, 1e-4 * height) << "frame " << worst_frame << ", skeleton height " << height;
  const auto s = d.get_json("/api/status");
  EXPECT_EQ(s["pose_source"], "skeleton");
  EXPECT_EQ(s["devices"][0]["backend"], "bvh-playback");
}

TEST(E2E, TheDaemonOnACmuClipGivesWhatTheCliWrites) {
  for (const char* clip :
       {"bvh/cmu_02_04_jump.bvh", "bvh/cmu_12_01_walk.bvh", "bvh/bvh_test1.bvh"}) {
    const auto f = test::shared_data_file(clip);
    if (!f) GTEST_SKIP() << test::skip_reason();
    SCOPED_TRACE(clip);
    expect_daemon_equals_cli(*f);
  }
}

// Operator joint editing (paper §5): an edit posted to the API moves that joint in the live
// Laplacian solve from the next frame, and the edits file the daemon gives back makes
// `toonstage stretch --edits` write the same poses.
TEST(E2E, AJointEditAppliesLiveAndItsFileGivesTheCliTheSamePoses) {
  const auto f = test::shared_data_file("bvh/bvh_test1.bvh");  // 75 frames at 30 Hz, L = 5
  if (!f) GTEST_SKIP() << test::skip_reason();
  const motion::MotionClip clip = motion::read_bvh(*f);
  const Eigen::MatrixX3d rest = motion::rest_positions(clip.skeleton);
  const double height = (rest.colwise().maxCoeff() - rest.colwise().minCoeff()).maxCoeff();
  std::vector<int> joints;  // the pose stream's: the non-end joints
  for (int j = 0; j < clip.skeleton.size(); ++j)
    if (!clip.skeleton.joint(j).is_end_site) joints.push_back(j);
  int edited = -1;  // the first end effector: a joint whose children are all end sites
  for (int j = 0; j < clip.skeleton.size() && edited < 0; ++j) {
    const auto& jt = clip.skeleton.joint(j);
    if (jt.is_end_site || jt.children.empty()) continue;
    bool leaf = true;
    for (int ch : jt.children) leaf = leaf && clip.skeleton.joint(ch).is_end_site;
    if (leaf) edited = j;
  }
  ASSERT_GE(edited, 0);
  const std::string name = clip.skeleton.joint(edited).name;
  const std::size_t k_edited =
      static_cast<std::size_t>(std::find(joints.begin(), joints.end(), edited) - joints.begin());

  StageOptions o;
  o.markers = "{backend: bvh-playback, file: \"" + f->string() + "\", loop: true}";
  o.cameras = false;
  o.client_buffer_frames = 64;
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(10)) << d.child().log();
  auto c = d.client();
  const httplib::Headers auth{{"Authorization", "Bearer " + d.token()}};
  const std::string edit =
      R"({"joint": ")" + name + R"(", "offset": [0, )" + std::to_string(0.1 * height) + ", 0]}";
  auto r = c.Post("/api/edits", edit, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401) << "edits need the token";
  r = c.Post("/api/edits", auth, R"({"joint": "NoSuchJoint", "offset": [0, 1, 0]})",
             "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 422);
  EXPECT_NE(r->body.find("NoSuchJoint"), std::string::npos) << r->body;
  r = c.Post("/api/edits", auth, edit, "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  EXPECT_EQ(d.get_json("/api/edits")["edits"].size(), 1u);

  // A whole loop of the clip after the edit: from the next time the clip starts over (a looping
  // playback counts on: the clip's frame is the pose's frame modulo the clip's length).
  const int n = clip.frame_count();
  std::map<int, nlohmann::json> poses;
  bool started = false;
  d.read_events([&](const std::string& kind, nlohmann::json& j) {
    if (kind != "pose") return true;
    const int t = static_cast<int>(j["frame"].get<std::int64_t>() % n);
    if (t == 0) started = true;
    if (started) poses[t] = std::move(j);
    return poses.size() < static_cast<std::size_t>(n);
  });
  ASSERT_EQ(poses.size(), static_cast<std::size_t>(n)) << d.child().log();

  test::TempDir dir("edits");
  r = c.Get("/api/edits.yaml");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  std::ofstream(dir.path() / "edits.yaml") << r->body;
  auto stretch_cli = [&](const std::vector<std::string>& extra, const fs::path& out) {
    std::vector<std::string> argv{TOONSTAGE_BIN, "stretch", f->string(), "-o", out.string()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    Child cli(argv, dir.path() / (out.stem().string() + ".log"));
    const auto rc = cli.wait(120s);
    EXPECT_TRUE(rc.has_value() && *rc == 0) << cli.log();
    return motion::read_bvh(out);
  };
  const auto with =
      stretch_cli({"--edits", (dir.path() / "edits.yaml").string()}, dir.path() / "with.bvh");
  const auto without = stretch_cli({}, dir.path() / "without.bvh");
  // Away from the loop's seam (the CLI's reflected ends, the daemon's continuing window).
  double worst = 0.0, lift = 0.0;
  int compared = 0;
  for (int t = 10; t < clip.frame_count() - 10; ++t) {
    if (!poses.count(t)) continue;
    ++compared;
    const Eigen::MatrixX3d p = motion::joint_positions(with.skeleton, with.frame(t));
    const Eigen::MatrixX3d q = motion::joint_positions(without.skeleton, without.frame(t));
    const auto& got = poses.at(t)["joints"];
    for (std::size_t k = 0; k < joints.size(); ++k)
      for (int a = 0; a < 3; ++a)
        worst = std::max(worst, std::abs(got[k][a].get<double>() - p(joints[k], a)));
    lift += got[k_edited][1].get<double>() - q(edited, 1);
  }
  ASSERT_GT(compared, 40);
  EXPECT_LE(worst, 1e-4 * height) << "the daemon's edited poses against the CLI's with its file";
  // The edit is a soft target in the solve (weight 1 beside the bones): it moves the joint up by a
  // good part of the 10 % of the height it asks for.
  EXPECT_GT(lift / compared, 0.03 * height) << name;

  r = c.Delete("/api/edits", auth);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(d.get_json("/api/edits")["edits"].size(), 0u);
}

// The systemd watchdog is fed from the stage threads' own turns: a playback that ended (no input)
// keeps the daemon alive and says it waits for markers. A listener on NOTIFY_SOCKET, as systemd.
TEST(E2E, TheWatchdogIsFedWhenInputStops) {
  const auto f = test::shared_data_file("bvh/bvh_test1.bvh");  // 75 frames at 30 Hz: 2.5 s
  if (!f) GTEST_SKIP() << test::skip_reason();
  NotifyListener notify;
  ASSERT_TRUE(notify.ok());
  StageOptions o;
  o.markers = "{backend: bvh-playback, file: \"" + f->string() + "\", loop: false}";
  o.cameras = false;
  o.extra = "pipeline: {watchdog_stall_s: 1.0}\n";
  ::setenv("NOTIFY_SOCKET", notify.path().c_str(), 1);
  ::setenv("WATCHDOG_USEC", "1000000", 1);  // fed every 0.5 s
  Daemon d(o);
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(75)) << d.child().log();
  const auto end = std::chrono::steady_clock::now();
  std::vector<std::pair<double, std::string>> got;  // seconds after the clip's end, datagram
  while (std::chrono::steady_clock::now() - end < 6500ms) {
    std::string m = notify.receive();
    if (!m.empty()) {
      got.emplace_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - end).count(),
          std::move(m));
    } else {
      std::this_thread::sleep_for(20ms);
    }
  }
  int late_watchdogs = 0;
  bool waiting = false;
  for (const auto& [t, m] : got) {
    if (m == "WATCHDOG=1" && t > 2.0) ++late_watchdogs;
    if (m.find("STATUS=waiting for markers") != std::string::npos) waiting = true;
  }
  EXPECT_GE(late_watchdogs, 6) << "the watchdog starved once the input stopped";
  EXPECT_TRUE(waiting) << "STATUS= never said the daemon waits for markers";
  EXPECT_EQ(d.get_json("/api/status")["state"], "waiting for markers");
  EXPECT_FALSE(d.child().wait(0s).has_value()) << "the daemon stopped";
}

// Issue 16 item 1: a stage powered up before its hub. The daemon starts, serves /api/status
// and says it waits for the hub (there and in STATUS=), and poses flow once the hub appears.
TEST(E2E, StartsWithoutTheHubAndStreamsWhenItIsPluggedIn) {
  NotifyListener notify;
  ASSERT_TRUE(notify.ok());
  StageOptions o;
  // The emulated hub is off the bus for the first 6 s of the daemon's life.
  o.markers = "{backend: hub-emulator, rate_hz: 120, faults: {absent_s: 6}}";
  o.cameras = false;
  ::setenv("NOTIFY_SOCKET", notify.path().c_str(), 1);
  Daemon d(o);
  ::unsetenv("NOTIFY_SOCKET");
  ASSERT_TRUE(d.ready()) << d.child().log();
  const auto st = d.get_json("/api/status");
  ASSERT_TRUE(st.is_object()) << d.child().log();
  EXPECT_EQ(st["state"], "waiting for the hub") << st.dump();
  EXPECT_EQ(st.value("poses_out", 1ull), 0u);
  nlohmann::json markers;
  for (const auto& dev : st["devices"])
    if (dev["kind"] == "markers") markers = dev;
  ASSERT_TRUE(markers.is_object()) << st.dump();
  EXPECT_EQ(markers["state"], "reconnecting") << markers.dump();
  EXPECT_FALSE(markers["connected"].get<bool>()) << markers.dump();
  EXPECT_EQ(markers["waiting"], "waiting for the hub");
  EXPECT_NE(markers["last_error"].get<std::string>().find("unplugged"), std::string::npos)
      << markers.dump();
  std::string ready;
  for (int i = 0; i < 100 && ready.empty(); ++i) {
    const std::string m = notify.receive();
    if (m.rfind("READY=1", 0) == 0)
      ready = m;
    else
      std::this_thread::sleep_for(20ms);
  }
  EXPECT_NE(ready.find("STATUS=waiting for the hub"), std::string::npos) << ready;
  // Plugged in at 6 s; the backoff's longest wait is 2 s.
  ASSERT_TRUE(d.wait_poses(120, 20s)) << d.child().log();
  const auto after = d.get_json("/api/status");
  EXPECT_EQ(after["state"], "running") << after.dump();
  for (const auto& dev : after["devices"]) {
    if (dev["kind"] != "markers") continue;
    EXPECT_EQ(dev["state"], "streaming") << dev.dump();
    EXPECT_TRUE(dev["connected"].get<bool>()) << dev.dump();
    EXPECT_FALSE(dev.contains("waiting")) << dev.dump();
    EXPECT_EQ(dev["reconnects"], 0) << "found, not lost and found again";
  }
  EXPECT_NE(d.child().log().find("waiting for the hub"), std::string::npos) << d.child().log();
  d.child().signal(SIGTERM);
  const auto rc = d.child().wait(10s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0);
}

TEST(E2E, PlaysABvhClipAtItsOwnRate) {
  const auto f = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!f) GTEST_SKIP() << test::skip_reason();
  StageOptions o;
  o.markers = "{backend: bvh-playback, file: \"" + f->string() + "\"}";
  o.cameras = false;
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(120)) << d.child().log();
  const auto s = d.get_json("/api/status");
  EXPECT_NEAR(s["marker_rate_hz"].get<double>(), 120.0, 0.01) << "the file's own Frame Time";
  EXPECT_EQ(s["devices"][0]["state"], "streaming");
}

TEST(E2E, AC3dOfAnotherLabsMarkerSetIsRefusedNamingTheKey) {
  const auto f = test::shared_data_file("c3d/Vicon.c3d");
  if (!f) GTEST_SKIP() << test::skip_reason();
  StageOptions o;
  o.markers = "{backend: c3d-playback, file: \"" + f->string() + "\"}";
  o.cameras = false;
  Daemon d(o);
  const auto rc = d.child().wait(30s);
  ASSERT_TRUE(rc.has_value()) << "the daemon kept running on markers it cannot solve";
  EXPECT_NE(*rc, 0);
  const std::string log = d.child().log();
  EXPECT_NE(log.find("markers.marker_set"), std::string::npos) << log;
  EXPECT_NE(log.find("missing: "), std::string::npos) << log;
}

// The LoG runs once: the toon figure is skinned from the stylized skeleton of the same frame, and
// the toon path's lookahead is the pose path's (the cage filter is not stacked by default).
TEST(E2E, TheToonFigureIsSkinnedFromThePoseStreamsSkeleton) {
  StageOptions o;
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(30)) << d.child().log();
  std::map<std::uint64_t, nlohmann::json> poses;
  std::vector<nlohmann::json> toons;
  d.read_events([&](const std::string& kind, nlohmann::json& j) {
    const auto frame = j["frame"].get<std::uint64_t>();  // before the move below
    if (kind == "pose") poses[frame] = std::move(j);
    if (kind == "toon") toons.push_back(std::move(j));
    return toons.size() < 12;
  });
  ASSERT_GE(toons.size(), 12u);
  int compared = 0;
  for (const auto& t : toons) {
    const auto it = poses.find(t["frame"].get<std::uint64_t>());
    if (it == poses.end()) continue;  // the pose came before this client connected
    ++compared;
    EXPECT_NEAR(t["lookahead_ms"].get<double>(), it->second["lookahead_ms"].get<double>(), 1e-3);
    const auto& a = t["joints"];
    const auto& b = it->second["joints"];
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k)
      for (int x = 0; x < 3; ++x) EXPECT_NEAR(a[k][x].get<double>(), b[k][x].get<double>(), 1e-5);
  }
  EXPECT_GE(compared, 8);
  EXPECT_EQ(d.get_json("/api/status")["surface_exaggeration"], "none");
}

// A dense captured surface (surface.source: a folder of mesh frames) is the toon view: the cage
// filter is its exaggeration (its lookahead at the capture's rate), the poses go on beside it.
TEST(E2E, ASurfaceCaptureIsCageFilteredIntoTheToonView) {
  test::TempDir seq("surface-capture");
  {
    Child skin({TOONSTAGE_BIN, "skin", "performer",
                (test::source_dir() / "tests/data/bvh/cmu_02_04_jump.bvh").string(), "-o",
                seq.path().string(), "--every", "4", "--frames", "200"},
               seq.path() / "skin.log");
    const auto rc = skin.wait(120s);
    ASSERT_TRUE(rc.has_value() && *rc == 0) << skin.log();
  }
  StageOptions o;
  o.cameras = false;
  o.extra =
      "surface: {source: {backend: surface-playback, folder: \"" + seq.path().string() + "\"}}\n";
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  std::vector<nlohmann::json> toons;
  double pose_lookahead = -1;
  d.read_events([&](const std::string& kind, nlohmann::json& j) {
    if (kind == "pose") pose_lookahead = j["lookahead_ms"].get<double>();
    if (kind == "toon") toons.push_back(std::move(j));
    return toons.size() < 5 || pose_lookahead < 0;
  });
  ASSERT_GE(toons.size(), 5u) << d.child().log();
  for (const auto& t : toons) {
    // 3σ of 50 ms at the capture's 30 Hz: 5 frames.
    EXPECT_NEAR(t["lookahead_ms"].get<double>(), 5 * 1000.0 / 30.0, 0.01);
    EXPECT_TRUE(t["joints"].empty()) << "a captured surface has no skeleton";
  }
  EXPECT_NEAR(pose_lookahead, 150.0, 0.01) << "the poses keep their own filter";
  const auto s = d.get_json("/api/status");
  bool surface = false;
  for (const auto& dev : s["devices"])
    if (dev["name"] == "surface") {
      surface = true;
      EXPECT_EQ(dev["state"], "streaming");
    }
  EXPECT_TRUE(surface);
  EXPECT_NE(d.child().log().find("surface capture: 6276 vertices"), std::string::npos)
      << d.child().log();
}

// Chosen explicitly, the cage filter is the figure's exaggeration instead of the skeleton's: the
// figure is skinned from the captured joints and the toon path's lookahead is the pose path's
// plus the cage filter's.
// render.view: CAMERA: the figure from that camera's calibrated pose over its image of the same
// instant. With the filter's amplitude and the elongation at 0 the figure is the captured pose, so
// it must cover the performer the simulated camera filmed: the photographed body (skin and
// clothes: neither the figure's one green, nor the outline's black, nor the stage's dark grey)
// shows only as a fringe at the silhouette's edge.
TEST(E2E, TheToonFigureIsDrawnOverTheChosenCamerasImage) {
  StageOptions o;
  o.camera_count = 2;  // the simulated cameras render on the CPU: two keep up on a loaded box
  o.render_width = 640;
  o.render_height = 360;  // 16:9 over the camera's 4:3: pillarboxed
  o.render_extra = "view: cam1, toon_map: ['#00c000'], outline: true";
  o.extra = "filter: {amplitude: 0}\nstretch: {elongation_gain: 0}\nappearance: {beta: 0}\n";
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  std::vector<double> offsets;
  double lookahead_ms = 0;
  d.read_events([&](const std::string& kind, nlohmann::json& j) {
    if (kind != "toon") return true;
    EXPECT_EQ(j["view"], "cam1");
    lookahead_ms = j["lookahead_ms"].get<double>();
    // Every frame with an image behind the figure states how far the image is from its instant.
    if (!j["view_offset_ms"].is_null()) offsets.push_back(j["view_offset_ms"].get<double>());
    return offsets.size() < 30;
  });
  ASSERT_EQ(offsets.size(), 30u) << d.child().log();
  EXPECT_NE(d.child().log().find("render.view: the toon figure over camera 'cam1'"),
            std::string::npos);
  // The camera runs at 30 Hz on the sync line's edges, the markers at 120 Hz: the image nearest
  // the figure's instant is typically within half a camera period of it. The simulated cameras
  // may fall behind on a loaded machine (then the frame says so); the issue's bound, the
  // lookahead, holds for the median.
  std::vector<double> a;
  for (double v : offsets) a.push_back(std::abs(v));
  std::nth_element(a.begin(), a.begin() + 15, a.end());
  EXPECT_LE(a[15], lookahead_ms) << ::testing::PrintToString(offsets);
  if (timing_checked()) {
    EXPECT_LE(a[15], 0.5 * 1000.0 / 30 + 2.0);
  }

  const std::vector<cv::Mat> frames = d.toon_frames(8);
  ASSERT_EQ(frames.size(), 8u);
  const int bar = (640 - 480) / 2;  // the 480x360 image in the middle
  double best = 1e9;
  for (const cv::Mat& img : frames) {
    ASSERT_EQ(img.cols, 640);
    ASSERT_EQ(img.rows, 360);
    int figure = 0, photo = 0, background = 0, bars = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // B G R
        const int b = p[0], g = p[1], r = p[2];
        if (x < bar - 2 || x >= 640 - bar + 2) {
          bars += (b < 12 && g < 12 && r < 12);
          continue;
        }
        if (x < bar + 2 || x >= 640 - bar - 2) continue;  // the bars' edges
        const bool green = g > 120 && g > r + 60 && g > b + 60;
        const bool dark = b < 70 && g < 70 && r < 70;  // the outline or the stage's background
        const bool grey = std::abs(b - 40) < 14 && std::abs(g - 40) < 14 && std::abs(r - 40) < 14;
        figure += green;
        background += grey;
        photo += !green && !dark;
      }
    // The pillarbox bars are black: the camera image is fitted, not stretched.
    EXPECT_GT(bars, 0.95 * 2 * (bar - 2) * 360) << bars;
    // The camera's background fills most of the picture (behind the figure: not white).
    EXPECT_GT(background, 480 * 360 / 2) << background;
    ASSERT_GT(figure, 1500) << "no toon figure in the frame";
    best = std::min(best, static_cast<double>(photo) / figure);
  }
  // The photographed performer is covered: what shows of it is a fringe along the outline
  // (a camera pose, scale or mirror error leaves most of the body showing in every frame).
  EXPECT_LT(best, 0.2);
  if (const char* dump = std::getenv("TOONSTAGE_E2E_DUMP")) cv::imwrite(dump, frames.back());
}

TEST(E2E, TheCageFilterRunsOnlyWhenChosen) {
  StageOptions o;
  o.cameras = false;
  o.extra = "surface: {exaggeration: cage}\n";
  Daemon d(o);
  ASSERT_TRUE(d.ready()) << d.child().log();
  std::vector<double> toon_lookahead;
  d.read_events([&](const std::string& kind, nlohmann::json& j) {
    if (kind == "toon") toon_lookahead.push_back(j["lookahead_ms"].get<double>());
    return toon_lookahead.size() < 3;
  });
  ASSERT_EQ(toon_lookahead.size(), 3u) << d.child().log();
  for (double l : toon_lookahead) EXPECT_NEAR(l, 300.0, 0.01);
  EXPECT_EQ(d.get_json("/api/status")["surface_exaggeration"], "cage");
  EXPECT_NE(d.child().log().find("cage filter (surface.exaggeration: cage)"), std::string::npos);
}

TEST(E2E, LiveParametersChangeWithoutRestartFromApiAndSighup) {
  Daemon d({});
  ASSERT_TRUE(d.ready()) << d.child().log();
  ASSERT_TRUE(d.wait_poses(30)) << d.child().log();
  EXPECT_NEAR(d.get_json("/api/status")["lookahead_ms"].get<double>(), 150.0, 1.0);
  auto c = d.client();
  httplib::Headers auth{{"Authorization", "Bearer " + d.token()}};
  auto r = c.Put("/api/params", auth, R"({"filter.mode":"live"})", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const auto before = d.get_json("/api/status")["poses_out"].get<std::uint64_t>();
  ASSERT_TRUE(d.wait_poses(before + 60));
  // Live mode: the lookahead drops to at most 2 frames at a frame boundary, poses keep flowing.
  EXPECT_LE(d.get_json("/api/status")["lookahead_ms"].get<double>(), 2 * 1000.0 / 120 + 0.01);
  // SIGHUP re-reads the file's live keys; a changed key that needs a restart is named in a
  // warning (it keeps its running value).
  std::string cfg = slurp(d.dir() / "stage.yaml");
  cfg += "filter: {sigma_s: 0.08}\nsurface: {cage_resolution: 16}\n";
  std::ofstream(d.dir() / "stage.yaml") << cfg;
  d.child().signal(SIGHUP);
  double sigma = 0;
  for (int i = 0; i < 100 && sigma != 0.08; ++i) {
    std::this_thread::sleep_for(20ms);
    sigma = d.get_json("/api/params")["params"]["filter.sigma_s"].get<double>();
  }
  EXPECT_DOUBLE_EQ(sigma, 0.08);
  for (int i = 0; i < 100 && d.child().log().find("need a restart") == std::string::npos; ++i)
    std::this_thread::sleep_for(20ms);
  EXPECT_NE(d.child().log().find("SIGHUP: changed but not applied, need a restart: "
                                 "surface.cage_resolution\n"),
            std::string::npos)
      << d.child().log();
  const auto s = d.get_json("/api/status");
  EXPECT_EQ(s["state"], "running");
  if (timing_checked()) {
    EXPECT_EQ(s["drops"].get<int>(), 0);
  }
}
