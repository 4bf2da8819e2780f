// The monitor server over loopback: endpoints, the bearer token, request limits, JSON
// validation, client bounds and slow clients.
#include <gtest/gtest.h>

#include <lo/lo.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <mutex>
#include <thread>

#include "core/stage/frames.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/monitor_server.hpp"
#include "firmware-host/daemon/osc_sender.hpp"

#include <httplib.h>  // last: its <resolv.h> macros clash with Eigen

using namespace toonstage;
using namespace toonstage::host;
using namespace std::chrono_literals;

namespace {

const std::string kToken = "test-token-0123456789abcdef";

// A loopback TCP connection to `port`; with `tiny_receive_buffer`, a reader that stalls at once.
int connect_loopback(int port, bool tiny_receive_buffer) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (tiny_receive_buffer) {
    const int tiny = 1;  // the kernel rounds it up to its minimum (a few KB)
    ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &tiny, sizeof tiny);
  }
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool send_all(int fd, const std::string& data) {
  return ::send(fd, data.data(), data.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(data.size());
}

// Sends `request` verbatim (as curl or a browser would, not as httplib::Client would) and reads
// one response: its status code, or 0 when none came within `timeout`.
int raw_http_status(int port, const std::string& request, std::chrono::milliseconds timeout) {
  const int fd = connect_loopback(port, false);
  if (fd < 0 || !send_all(fd, request)) {
    if (fd >= 0) ::close(fd);
    return 0;
  }
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(timeout.count() / 1000);
  tv.tv_usec = static_cast<suseconds_t>((timeout.count() % 1000) * 1000);
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string got;
  char buf[4096];
  while (got.find("\r\n") == std::string::npos) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  int status = 0;
  if (got.rfind("HTTP/1.1 ", 0) == 0) status = std::atoi(got.c_str() + 9);
  return status;
}

std::size_t entries(const char* dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

// Polls until the process has no more threads and fds than given (and `also` holds), or the
// deadline passes; returns the last sample.
struct Resources {
  std::size_t threads = 0, fds = 0;
};
Resources settle(
    const Resources& before, std::chrono::milliseconds within,
    const std::function<bool()>& also = [] { return true; }) {
  const auto deadline = std::chrono::steady_clock::now() + within;
  Resources now;
  do {
    std::this_thread::sleep_for(50ms);
    now = {entries("/proc/self/task"), entries("/proc/self/fd")};
  } while ((now.threads > before.threads || now.fds > before.fds || !also()) &&
           std::chrono::steady_clock::now() < deadline);
  return now;
}
// The baseline, once the server's worker pool is up: httplib starts its workers after
// is_running() turns true, and serves a first request only when all of them exist.
Resources resources_now() {
  return {entries("/proc/self/task"), entries("/proc/self/fd")};
}
Resources baseline(int port) {
  EXPECT_EQ(raw_http_status(port, "GET /api/clock HTTP/1.1\r\nHost: x\r\n\r\n", 2s), 200);
  std::this_thread::sleep_for(100ms);  // that connection's worker has closed its socket
  return resources_now();
}

class MonitorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    MonitorOptions o;
    o.bind = "127.0.0.1";
    o.port = 0;
    o.token = kToken;
    o.max_clients = 3;
    o.client_buffer = 2;
    o.max_request_bytes = 1024;
    MonitorHandlers h;
    h.status = [] { return nlohmann::json{{"state", "running"}}; };
    h.metrics = [] { return std::string("toonstage_up 1\n"); };
    h.params = [this] {
      std::lock_guard lock(mutex_);
      return live_params_document(params_);
    };
    h.set_params = [this](const nlohmann::json& patch, std::string* err) {
      std::lock_guard lock(mutex_);
      return apply_json(patch, params_, err);
    };
    h.start_take = [this](const std::string& name, nlohmann::json* out) {
      last_take_ = name;
      *out = {{"take", name}};
      return Status::ok();
    };
    h.stop_take = [](nlohmann::json*) { return Status(Status::Code::kNotFound, "no take"); };
    h.takes = [] { return nlohmann::json::array(); };
    h.skeleton_json = [] { return std::string(R"({"names":["a"],"parents":[-1]})"); };
    server_ = std::make_unique<MonitorServer>(o, h);
    ASSERT_TRUE(server_->start());
    ASSERT_GT(server_->port(), 0);
  }
  void TearDown() override { server_->stop(); }

  httplib::Client client() {
    httplib::Client c("127.0.0.1", server_->port());
    c.set_tcp_nodelay(true);
    c.set_read_timeout(5, 0);
    return c;
  }
  httplib::Headers auth(const std::string& t = kToken) {
    return {{"Authorization", "Bearer " + t}};
  }

  std::unique_ptr<MonitorServer> server_;
  std::mutex mutex_;
  LiveParams params_;
  std::string last_take_;
};

}  // namespace

TEST_F(MonitorTest, PageStatusMetricsAndParams) {
  auto c = client();
  auto r = c.Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->body.find("/stream.mjpeg"), std::string::npos);
  EXPECT_NE(r->body.find("EventSource(\"/events\")"), std::string::npos);
  r = c.Get("/api/status");
  ASSERT_TRUE(r);
  EXPECT_EQ(nlohmann::json::parse(r->body)["state"], "running");
  r = c.Get("/metrics");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->get_header_value("Content-Type").rfind("text/plain; version=0.0.4", 0), 0u);
  r = c.Get("/api/params");
  ASSERT_TRUE(r);
  const auto j = nlohmann::json::parse(r->body);
  EXPECT_DOUBLE_EQ(j["params"]["filter.sigma_s"].get<double>(), 0.05);
  EXPECT_EQ(j["schema"].size(), live_param_specs().size());
  r = c.Get("/nope");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  EXPECT_NE(r->body.find("error"), std::string::npos);
}

TEST_F(MonitorTest, StateChangesNeedTheBearerToken) {
  auto c = client();
  const std::string body = R"({"filter.sigma_s": 0.08})";
  auto r = c.Put("/api/params", body, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  EXPECT_EQ(r->get_header_value("WWW-Authenticate").rfind("Bearer", 0), 0u);
  r = c.Put("/api/params", auth("wrong-token-0123456789abcdef"), body, "application/json");
  EXPECT_EQ(r->status, 401);
  r = c.Post("/api/takes", body, "application/json");
  EXPECT_EQ(r->status, 401);
  r = c.Post("/api/takes/stop", "", "application/json");
  EXPECT_EQ(r->status, 401);
  r = c.Put("/api/params", auth(), body, "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(r->body)["params"]["filter.sigma_s"].get<double>(), 0.08);
  EXPECT_GE(server_->counters().unauthorized, 4u);
}

TEST_F(MonitorTest, BadBodiesGetClear4xx) {
  auto c = client();
  auto r = c.Put("/api/params", auth(), "{}", "text/plain");
  EXPECT_EQ(r->status, 415);
  r = c.Put("/api/params", auth(), "{not json", "application/json");
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(r->body.find("invalid JSON"), std::string::npos);
  r = c.Put("/api/params", auth(), "[1,2]", "application/json");
  EXPECT_EQ(r->status, 400);
  r = c.Put("/api/params", auth(), R"({"filter.sigma_s": 99})", "application/json");
  EXPECT_EQ(r->status, 422);
  EXPECT_NE(r->body.find("filter.sigma_s"), std::string::npos);
  r = c.Put("/api/params", auth(), R"({"bogus": 1})", "application/json");
  EXPECT_EQ(r->status, 422);
  r = c.Put("/api/params", auth(), std::string(4096, ' ') + "{}", "application/json");
  EXPECT_EQ(r->status, 413);
  r = c.Post("/api/takes/stop", auth(), "", "application/json");
  EXPECT_EQ(r->status, 404);
}

TEST_F(MonitorTest, TakeNamesCannotTraverse) {
  auto c = client();
  for (const char* bad : {R"({"name":"../etc"})", R"({"name":"a/b"})", R"({"name":".x"})",
                          R"({"name":5})", R"({"nome":"a"})"}) {
    auto r = c.Post("/api/takes", auth(), bad, "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 422) << bad;
  }
  EXPECT_TRUE(last_take_.empty());
  auto r = c.Post("/api/takes", auth(), R"({"name":"take_1"})", "application/json");
  EXPECT_EQ(r->status, 201);
  EXPECT_EQ(last_take_, "take_1");
}

TEST_F(MonitorTest, MjpegAndEventsStream) {
  std::atomic<bool> stop{false};
  std::thread pub([&] {
    while (!stop) {
      server_->publish_jpeg(std::string(1000, 'J'));
      server_->publish_event("pose", R"({"frame":1})");
      std::this_thread::sleep_for(5ms);
    }
  });
  std::string mjpeg, events;
  {
    auto c = client();
    c.Get("/stream.mjpeg", [&](const char* d, size_t n) {
      mjpeg.append(d, n);
      return mjpeg.size() < 5000;
    });
    c.Get("/events", [&](const char* d, size_t n) {
      events.append(d, n);
      return events.find("event: pose") == std::string::npos;
    });
  }
  stop = true;
  pub.join();
  EXPECT_NE(mjpeg.find("--toonframe\r\nContent-Type: image/jpeg\r\nContent-Length: 1000"),
            std::string::npos);
  EXPECT_NE(events.find("event: skeleton\ndata: {\"names\":[\"a\"]"), std::string::npos);
  EXPECT_NE(events.find("event: pose\ndata: {\"frame\":1}"), std::string::npos);
}

// The time from a message's origin to its bytes written to a client's socket is kept per
// stream; untimed messages (origin 0) are not counted.
TEST_F(MonitorTest, WriteLatencyIsTimedFromTheMessagesOrigin) {
  std::atomic<bool> stop{false};
  std::thread pub([&] {
    while (!stop) {
      const auto now = toonstage::stage::monotonic_now_ns();
      server_->publish_event("pose", R"({"frame":2})", now - 3'000'000);  // 3 ms ago
      server_->publish_event("note", R"({"frame":0})");                   // not timed
      server_->publish_jpeg(std::string(1000, 'J'), now - 5'000'000);
      std::this_thread::sleep_for(5ms);
    }
  });
  {
    auto c = client();
    int poses = 0;
    std::string events;
    c.Get("/events", [&](const char* d, size_t n) {
      events.append(d, n);
      for (std::size_t p; (p = events.find("event: pose")) != std::string::npos;)
        events.erase(0, p + 11), ++poses;
      return poses < 5;
    });
    std::size_t bytes = 0;
    c.Get("/stream.mjpeg", [&](const char*, size_t n) { return (bytes += n) < 5000; });
  }
  stop = true;
  pub.join();
  const auto ev = server_->event_write_latency(), toon = server_->toon_write_latency();
  EXPECT_GE(ev.count, 5u);
  EXPECT_GE(ev.p50_ms, 3.0);
  EXPECT_LT(ev.p50_ms, 1000.0);
  EXPECT_GE(toon.count, 3u);
  EXPECT_GE(toon.p50_ms, 5.0);
}

TEST_F(MonitorTest, StreamingClientsAreBoundedAndSlowOnesNeverBlockPublish) {
  // Three clients that connect and never read (the limit is 3); a fourth gets 503.
  std::vector<std::thread> idle;
  std::atomic<bool> release{false};
  for (int i = 0; i < 3; ++i) {
    idle.emplace_back([&] {
      auto c = client();
      c.Get("/stream.mjpeg", [&](const char*, size_t) {
        while (!release) std::this_thread::sleep_for(5ms);  // a stalled reader
        return false;
      });
    });
  }
  for (int i = 0; i < 200 && server_->counters().mjpeg_clients < 3; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_EQ(server_->counters().mjpeg_clients, 3u);
  auto c = client();
  auto r = c.Get("/events");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  // Publishing big frames to stalled clients stays fast: their own buffers drop the oldest.
  const std::string frame(200 * 1024, 'x');
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 300; ++i) server_->publish_jpeg(frame);
  const auto dt = std::chrono::steady_clock::now() - t0;
  EXPECT_LT(dt, 2s);  // 60 MB into sockets nobody reads would block for good
  EXPECT_GT(server_->counters().client_drops, 0u);
  release = true;
  for (auto& t : idle) t.join();
}

TEST_F(MonitorTest, StalledMjpegClientThatLeavesReleasesItsThreadAndFd) {
  // The soak's stalled viewer: it asks for the MJPEG stream, never reads (a tiny receive buffer
  // fills at once, the server blocks in a write), then goes away.
  std::atomic<bool> stop{false};
  std::thread pub([&] {
    const std::string frame(64 * 1024, 'J');
    while (!stop) {
      server_->publish_jpeg(frame);
      std::this_thread::sleep_for(20ms);
    }
  });
  const Resources before = baseline(server_->port());
  const int fd = connect_loopback(server_->port(), true);
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(send_all(fd, "GET /stream.mjpeg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"));
  for (int i = 0; i < 200 && server_->counters().mjpeg_clients < 1; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_EQ(server_->counters().mjpeg_clients, 1u);
  std::this_thread::sleep_for(1500ms);  // both socket buffers full: the server blocks on it
  ::close(fd);
  // Well inside the 5 s write timeout: the reset peer fails the blocked write at once.
  const Resources after =
      settle(before, 3s, [&] { return server_->counters().mjpeg_clients == 0; });
  stop = true;
  pub.join();
  EXPECT_EQ(server_->counters().mjpeg_clients, 0u);
  EXPECT_LE(after.threads, before.threads);
  EXPECT_LE(after.fds, before.fds);
}

TEST_F(MonitorTest, MjpegViewerThatLeavesWhileNoFrameComesIsReleased) {
  // A viewer that stalls and leaves while the stage publishes nothing (a stalled camera or
  // renderer): no write ever fails, so only an idle repeat of the last part finds it gone.
  // Before that, its worker waited on its queue with the socket open until the next frame.
  server_->publish_jpeg(std::string(1000, 'J'));
  const Resources before = baseline(server_->port());
  const int fd = connect_loopback(server_->port(), true);
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(send_all(fd, "GET /stream.mjpeg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"));
  for (int i = 0; i < 200 && server_->counters().mjpeg_clients < 1; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_EQ(server_->counters().mjpeg_clients, 1u);
  std::this_thread::sleep_for(300ms);  // the latest frame went out; the worker waits for more
  ::close(fd);
  const Resources after =
      settle(before, 5s, [&] { return server_->counters().mjpeg_clients == 0; });
  EXPECT_EQ(server_->counters().mjpeg_clients, 0u);
  EXPECT_LE(after.threads, before.threads);
  EXPECT_LE(after.fds, before.fds);
}

TEST(MonitorBodylessRequests, TakeStopWithoutContentLengthStopsTheTake) {
  // `curl -X POST URL/api/takes/stop` (the soak, an operator) sends neither Content-Length nor
  // a body. cpp-httplib 0.11 then read "until close", answered 400 after its 5 s read timeout,
  // and the take (here: a recorder thread holding a file, like the daemon's) never stopped:
  // the soak's "one thread and one fd stay".
  std::mutex m;
  std::thread recorder;
  std::atomic<bool> recording{false};
  int file = -1;
  MonitorHandlers h;
  h.start_take = [&](const std::string&, nlohmann::json* out) {
    std::lock_guard lock(m);
    if (recording) return Status(Status::Code::kBusy, "a take is running");
    file = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    recording = true;
    recorder = std::thread([&] {
      while (recording) std::this_thread::sleep_for(5ms);
    });
    *out = {{"take", "t"}};
    return Status::ok();
  };
  h.stop_take = [&](nlohmann::json* out) {
    std::lock_guard lock(m);
    if (!recording) return Status(Status::Code::kNotFound, "no take");
    recording = false;
    recorder.join();
    ::close(file);
    *out = {{"take", "t"}};
    return Status::ok();
  };
  MonitorOptions o;
  o.port = 0;
  o.token = kToken;
  MonitorServer server(o, h);
  ASSERT_TRUE(server.start());
  const std::string auth = "Authorization: Bearer " + kToken + "\r\n";
  const Resources before = baseline(server.port());
  EXPECT_EQ(raw_http_status(server.port(),
                            "POST /api/takes HTTP/1.1\r\nHost: x\r\n" + auth +
                                "Content-Type: application/json\r\nContent-Length: 2\r\n\r\n{}",
                            2s),
            201);
  EXPECT_TRUE(recording);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(raw_http_status(server.port(),
                            "POST /api/takes/stop HTTP/1.1\r\nHost: x\r\n" + auth + "\r\n", 3s),
            200);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  EXPECT_FALSE(recording);
  const Resources after = settle(before, 2s);
  EXPECT_LE(after.threads, before.threads);
  EXPECT_LE(after.fds, before.fds);
  // Without a body and a token, or on a path that does not exist: a prompt 4xx, not a wait.
  EXPECT_EQ(raw_http_status(server.port(), "POST /api/takes/stop HTTP/1.1\r\nHost: x\r\n\r\n", 2s),
            401);
  EXPECT_EQ(raw_http_status(server.port(), "POST /nope HTTP/1.1\r\nHost: x\r\n\r\n", 2s), 404);
  EXPECT_EQ(
      raw_http_status(server.port(), "PUT /api/params HTTP/1.1\r\nHost: x\r\n" + auth + "\r\n", 2s),
      415);
  // An empty POST /api/takes starts a take with a generated name.
  EXPECT_EQ(
      raw_http_status(server.port(), "POST /api/takes HTTP/1.1\r\nHost: x\r\n" + auth + "\r\n", 2s),
      201);
  nlohmann::json out;
  EXPECT_TRUE(h.stop_take(&out));
  server.stop();
}

TEST(OscSender, BundleArrivesAtALibloServer) {
  std::atomic<int> frames{0}, positions{0};
  lo_server_thread st = lo_server_thread_new_with_proto(nullptr, LO_UDP, nullptr);
  ASSERT_NE(st, nullptr);
  const int port = lo_server_thread_get_port(st);
  lo_server_thread_add_method(
      st, "/t/frame", "hhd",
      [](const char*, const char*, lo_arg** argv, int, lo_message, void* user) {
        if (argv[0]->h == 42) static_cast<std::atomic<int>*>(user)->fetch_add(1);
        return 0;
      },
      &frames);
  lo_server_thread_add_method(
      st, "/t/joint/Hips/position", "fff",
      [](const char*, const char*, lo_arg** argv, int, lo_message, void* user) {
        if (argv[1]->f == 2.0f) static_cast<std::atomic<int>*>(user)->fetch_add(1);
        return 0;
      },
      &positions);
  lo_server_thread_start(st);
  OscSender osc;
  ASSERT_TRUE(osc.open("127.0.0.1", port, "/t", {"Hips", "Spine"}));
  Eigen::MatrixX3d P(2, 3);
  P << 1, 2, 3, 4, 5, 6;
  OscPose pose;
  pose.frame = 42;
  pose.positions = &P;
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(osc.send(pose));
  for (int i = 0; i < 200 && frames < 3; ++i) std::this_thread::sleep_for(5ms);
  lo_server_thread_free(st);
  EXPECT_EQ(frames.load(), 3);
  EXPECT_EQ(positions.load(), 3);
}
