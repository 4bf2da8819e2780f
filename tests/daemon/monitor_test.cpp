// The monitor server over loopback: endpoints, the bearer token, request limits, JSON
// validation, client bounds and slow clients.
#include <gtest/gtest.h>

#include <lo/lo.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <mutex>
#include <thread>

#include "core/common/thread_priority.hpp"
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

// A TCP connection to 127.0.0.1:`port` from the loopback source address `source` (any of
// 127.0.0.0/8 is local on lo, no address needs adding), non-blocking when asked; -1 on failure.
int connect_from(const char* source, int port, bool nonblocking = false) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in src{};
  src.sin_family = AF_INET;
  ::inet_pton(AF_INET, source, &src.sin_addr);
  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_port = htons(static_cast<std::uint16_t>(port));
  dst.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&src), sizeof src) != 0 ||
      ::connect(fd, reinterpret_cast<const sockaddr*>(&dst), sizeof dst) != 0) {
    ::close(fd);
    return -1;
  }
  if (nonblocking) ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  return fd;
}

// Reads a whole response (until the server closes, or `timeout`); "" when none came.
std::string read_response(int fd, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::string got;
  char buf[4096];
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  return got;
}

int status_of(const std::string& response) {
  return response.rfind("HTTP/1.1 ", 0) == 0 ? std::atoi(response.c_str() + 9) : 0;
}

// The scheduling policies of this process's threads.
std::vector<int> thread_policies() {
  std::vector<int> out;
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) {
    const int tid = std::atoi(e.path().filename().c_str());
    const int pol = ::sched_getscheduler(tid);
    if (pol >= 0) out.push_back(pol & ~SCHED_RESET_ON_FORK);
  }
  return out;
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
  EXPECT_EQ(raw_http_status(port, "GET /api/clock HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 2s), 200);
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
                            "POST /api/takes HTTP/1.1\r\nHost: 127.0.0.1\r\n" + auth +
                                "Content-Type: application/json\r\nContent-Length: 2\r\n\r\n{}",
                            2s),
            201);
  EXPECT_TRUE(recording);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(
      raw_http_status(server.port(),
                      "POST /api/takes/stop HTTP/1.1\r\nHost: 127.0.0.1\r\n" + auth + "\r\n", 3s),
      200);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  EXPECT_FALSE(recording);
  const Resources after = settle(before, 2s);
  EXPECT_LE(after.threads, before.threads);
  EXPECT_LE(after.fds, before.fds);
  // Without a body and a token, or on a path that does not exist: a prompt 4xx, not a wait.
  EXPECT_EQ(raw_http_status(server.port(),
                            "POST /api/takes/stop HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 2s),
            401);
  EXPECT_EQ(raw_http_status(server.port(), "POST /nope HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 2s),
            404);
  EXPECT_EQ(raw_http_status(server.port(),
                            "PUT /api/params HTTP/1.1\r\nHost: 127.0.0.1\r\n" + auth + "\r\n", 2s),
            415);
  // An empty POST /api/takes starts a take with a generated name.
  EXPECT_EQ(raw_http_status(server.port(),
                            "POST /api/takes HTTP/1.1\r\nHost: 127.0.0.1\r\n" + auth + "\r\n", 2s),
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

// --- Exhaustion by unauthenticated clients (issue 16, item 8) ---------------------------------

namespace {
struct DefaultServer {
  DefaultServer() {
    MonitorOptions o;  // the shipped limits
    o.port = 0;
    o.token = kToken;
    MonitorHandlers h;
    h.status = [] { return nlohmann::json{{"state", "running"}}; };
    h.skeleton_json = [] { return std::string(R"({"names":["a"],"parents":[-1]})"); };
    server = std::make_unique<MonitorServer>(o, h);
    EXPECT_TRUE(server->start());
  }
  ~DefaultServer() { server->stop(); }
  int port() const { return server->port(); }
  std::unique_ptr<MonitorServer> server;
};

const std::string kStatusRequest = "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";

void close_all(std::vector<int>& fds) {
  for (int fd : fds) ::close(fd);
  fds.clear();
}
}  // namespace

// The issue's measurement: 500 idle connections and 60 slowloris clients (a header line every
// 100 ms, never the blank line) from 127.0.0.3; a client from 127.0.0.2 still gets /api/status
// in under a second. With cpp-httplib's own accept loop each of them held one of the 36 workers
// for a read timeout (5 s, renewed by every slow byte) and the new client queued behind them.
TEST(MonitorLimits, IdleAndSlowClientsFromOneAddressDoNotStarveAnother) {
  DefaultServer s;
  std::vector<int> idle, slow;
  for (int i = 0; i < 500; ++i) {
    const int fd = connect_from("127.0.0.3", s.port(), true);
    ASSERT_GE(fd, 0) << "connection " << i;
    idle.push_back(fd);
  }
  for (int i = 0; i < 60; ++i) {
    const int fd = connect_from("127.0.0.3", s.port(), true);
    ASSERT_GE(fd, 0);
    send_all(fd, "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n");
    slow.push_back(fd);
  }
  std::atomic<bool> stop{false};
  std::thread dribble([&] {
    for (int n = 0; !stop; ++n) {
      const std::string line = "X-Slow-" + std::to_string(n) + ": a\r\n";
      for (int fd : slow) ::send(fd, line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      std::this_thread::sleep_for(100ms);
    }
  });
  std::this_thread::sleep_for(500ms);  // the attack is in place
  double worst_ms = 0;
  for (int i = 0; i < 5; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const int fd = connect_from("127.0.0.2", s.port());
    ASSERT_GE(fd, 0);
    ASSERT_TRUE(send_all(fd, kStatusRequest));
    const std::string r = read_response(fd, 3s);
    ::close(fd);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    worst_ms = std::max(worst_ms, ms);
    EXPECT_EQ(status_of(r), 200) << r;
    EXPECT_NE(r.find("\"running\""), std::string::npos);
    std::this_thread::sleep_for(100ms);
  }
  stop = true;
  dribble.join();
  std::printf(
      "[ measure  ] /api/status from 127.0.0.2 under 500 idle + 60 slowloris "
      "connections from 127.0.0.3: worst of 5 %.2f ms\n",
      worst_ms);
  ::testing::Test::RecordProperty("status_under_attack_worst_ms", std::to_string(worst_ms));
  EXPECT_LT(worst_ms, 1000.0);
  close_all(idle);
  close_all(slow);
}

// Connections per client address are bounded: of 200 idle connections from one address, the
// server closes all but its per-client limit at once (it kept every one before).
TEST(MonitorLimits, ConnectionsPerClientAddressAreBounded) {
  DefaultServer s;
  std::vector<int> fds;
  for (int i = 0; i < 200; ++i) {
    const int fd = connect_from("127.0.0.3", s.port(), true);
    ASSERT_GE(fd, 0);
    fds.push_back(fd);
  }
  std::this_thread::sleep_for(500ms);
  int closed = 0;
  for (int fd : fds) {
    char c;
    if (::recv(fd, &c, 1, MSG_DONTWAIT) >= 0 || errno == ECONNRESET) ++closed;  // EOF/503/RST
  }
  EXPECT_GE(closed, 200 - 32);
  EXPECT_LT(closed, 200);  // the first ones are kept (until they time out)
  close_all(fds);
  // Another address is not affected.
  const int fd = connect_from("127.0.0.2", s.port());
  ASSERT_TRUE(send_all(fd, kStatusRequest));
  EXPECT_EQ(status_of(read_response(fd, 2s)), 200);
  ::close(fd);
}

// At the total bound (128) the oldest connection still sending its request makes room: idle
// connections from many addresses (20 each from 127.0.1.1-10, under the per-client bound) do
// not lock a newcomer out.
TEST(MonitorLimits, AtTheTotalBoundTheOldestUnfinishedRequestMakesRoom) {
  DefaultServer s;
  std::vector<int> fds;
  for (int a = 1; a <= 10; ++a) {
    const std::string src = "127.0.1." + std::to_string(a);
    for (int i = 0; i < 20; ++i) {
      const int fd = connect_from(src.c_str(), s.port(), true);
      ASSERT_GE(fd, 0);
      fds.push_back(fd);
    }
  }
  // Eviction runs on the gate's thread: give it up to 5 s on a loaded machine.
  for (int i = 0; i < 500 && s.server->counters().evicted_connections < 72; ++i)
    std::this_thread::sleep_for(10ms);
  // An accepted connection is counted before the gate evicts for it: let that settle.
  for (int i = 0; i < 100 && s.server->counters().open_connections > 128u; ++i)
    std::this_thread::sleep_for(10ms);
  const MonitorCounters c = s.server->counters();
  EXPECT_LE(c.open_connections, 128u);
  EXPECT_GE(c.evicted_connections, 72u);
  const int fd = connect_from("127.0.0.2", s.port());
  ASSERT_TRUE(send_all(fd, kStatusRequest));
  EXPECT_EQ(status_of(read_response(fd, 2s)), 200);
  ::close(fd);
  close_all(fds);
}

// A whole request has a deadline: a client that sends a header byte every 250 ms (never idle
// for a read timeout) is cut off once the request deadline passes.
TEST(MonitorLimits, AWholeRequestHasADeadline) {
  DefaultServer s;
  const int fd = connect_from("127.0.0.3", s.port(), true);
  ASSERT_GE(fd, 0);
  send_all(fd, "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ");
  const auto t0 = std::chrono::steady_clock::now();
  bool closed = false;
  while (std::chrono::steady_clock::now() - t0 < 12s) {
    if (::send(fd, "a", 1, MSG_NOSIGNAL) != 1) {
      closed = true;
      break;
    }
    char buf[256];
    const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n == 0 || (n < 0 && errno != EAGAIN)) {
      closed = true;
      break;
    }
    if (n > 0) {
      EXPECT_EQ(std::string(buf, 12), "HTTP/1.1 408");
    }
    std::this_thread::sleep_for(250ms);
  }
  const auto dt = std::chrono::steady_clock::now() - t0;
  ::close(fd);
  EXPECT_TRUE(closed);
  EXPECT_LT(dt, 7s);  // the default deadline is 5 s
}

// A client that half-closes after sending its request (printf ... | nc -N) is still answered.
TEST(MonitorLimits, AHalfClosedRequestIsAnswered) {
  DefaultServer s;
  const int fd = connect_from("127.0.0.2", s.port());
  ASSERT_TRUE(send_all(fd, kStatusRequest));
  ::shutdown(fd, SHUT_WR);
  EXPECT_EQ(status_of(read_response(fd, 2s)), 200);
  ::close(fd);
}

// Headers are limited in count and in bytes: 431, not a worker reading on.
TEST(MonitorLimits, HeadersAreLimitedInCountAndBytes) {
  DefaultServer s;
  std::string many = "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (int i = 0; i < 200; ++i) many += "X-" + std::to_string(i) + ": 1\r\n";
  EXPECT_EQ(raw_http_status(s.port(), many + "\r\n", 2s), 431);
  std::string big = "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (int i = 0; i < 40; ++i)
    big += "X-" + std::to_string(i) + ": " + std::string(500, 'b') + "\r\n";
  EXPECT_EQ(raw_http_status(s.port(), big + "\r\n", 2s), 431);
  // A large head that never ends is refused as soon as it passes the limit.
  EXPECT_EQ(raw_http_status(s.port(), big, 2s), 431);
  // An ordinary request still works.
  EXPECT_EQ(raw_http_status(s.port(), kStatusRequest, 2s), 200);
}

// --- DNS rebinding and framing (issue 16, item 9) --------------------------------------------

// A page on another origin reaches the monitor only through a name of its own (DNS rebinding:
// evil.example resolved to 127.0.0.1). Such a Host is refused for every endpoint.
TEST(MonitorHost, RequestsForAnotherHostAreRefused) {
  DefaultServer s;
  for (const char* path : {"/api/status", "/events", "/stream.mjpeg", "/", "/api/params"}) {
    const std::string req = std::string("GET ") + path +
                            " HTTP/1.1\r\nHost: evil.example:" + std::to_string(s.port()) +
                            "\r\n\r\n";
    EXPECT_EQ(raw_http_status(s.port(), req, 2s), 421) << path;
  }
  EXPECT_EQ(
      raw_http_status(s.port(), "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1.evil\r\n\r\n", 2s),
      421);
  // The monitor's own names: the bind address, loopback, the machine's hostname.
  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  for (const std::string& h :
       {std::string("127.0.0.1"), "127.0.0.1:" + std::to_string(s.port()), std::string("localhost"),
        "LOCALHOST:" + std::to_string(s.port()), std::string("[::1]:8080"), std::string(host)}) {
    EXPECT_EQ(raw_http_status(s.port(), "GET /api/status HTTP/1.1\r\nHost: " + h + "\r\n\r\n", 2s),
              200)
        << h;
  }
}

TEST(MonitorHost, ConfiguredNamesAreAccepted) {
  MonitorOptions o;
  o.port = 0;
  o.token = kToken;
  o.allowed_hosts = {"stage-01.lan", "10.0.0.7"};
  MonitorHandlers h;
  h.status = [] { return nlohmann::json{{"state", "running"}}; };
  MonitorServer server(o, h);
  ASSERT_TRUE(server.start());
  auto status_for = [&](const std::string& host) {
    return raw_http_status(server.port(), "GET /api/status HTTP/1.1\r\nHost: " + host + "\r\n\r\n",
                           2s);
  };
  EXPECT_EQ(status_for("stage-01.lan"), 200);
  EXPECT_EQ(status_for("Stage-01.LAN.:8080"), 200);
  EXPECT_EQ(status_for("10.0.0.7:8080"), 200);
  EXPECT_EQ(status_for("stage-02.lan"), 421);
  server.stop();
}

// No other origin may frame the page (clickjacking the controls).
TEST_F(MonitorTest, ResponsesForbidFraming) {
  auto c = client();
  for (const char* path : {"/", "/api/status", "/nope"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->get_header_value("Content-Security-Policy"), "frame-ancestors 'none'") << path;
    EXPECT_EQ(r->get_header_value("X-Frame-Options"), "DENY") << path;
  }
}

// The page keeps the token for its tab only (sessionStorage), never in localStorage, which
// outlives the tab and is readable by any later page of the same origin.
TEST_F(MonitorTest, ThePageKeepsTheTokenOutOfLocalStorage) {
  auto r = client().Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->body.find("localStorage.setItem"), std::string::npos);
  EXPECT_EQ(r->body.find("localStorage.getItem"), std::string::npos);
  EXPECT_NE(r->body.find("sessionStorage"), std::string::npos);
}

// An /events client without the token must not get a real-time (SCHED_FIFO) writer thread: a
// stranger could otherwise make up to max_clients threads preempt the pose path.
TEST(MonitorRealtime, OnlyAuthenticatedSseClientsGetARealtimeWriter) {
  set_latency_critical_priority(10);
  bool rt_allowed = false;
  std::thread([&] {
    rt_allowed = make_thread_latency_critical(10) == LatencyScheduling::kRealtime;
  }).join();
  if (!rt_allowed) {
    set_latency_critical_priority(0);
    GTEST_SKIP() << "SCHED_FIFO is refused here (no CAP_SYS_NICE / RLIMIT_RTPRIO)";
  }
  DefaultServer s;
  auto fifo_threads = [] {
    const auto p = thread_policies();
    return std::count(p.begin(), p.end(), SCHED_FIFO);
  };
  auto open_events = [&](const std::string& extra) {
    const int fd = connect_loopback(s.port(), false);
    send_all(fd, "GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n" + extra + "\r\n");
    char buf[512];
    timeval tv{2, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    EXPECT_GT(::recv(fd, buf, sizeof buf, 0), 0);  // the stream started
    std::this_thread::sleep_for(200ms);
    return fd;
  };
  EXPECT_EQ(fifo_threads(), 0);
  int fd = open_events("");
  EXPECT_EQ(fifo_threads(), 0) << "an unauthenticated SSE client got a SCHED_FIFO thread";
  ::close(fd);
  fd = open_events("Authorization: Bearer wrong-token-0123456789\r\n");
  EXPECT_EQ(fifo_threads(), 0);
  ::close(fd);
  fd = open_events("Authorization: Bearer " + kToken + "\r\n");
  EXPECT_EQ(fifo_threads(), 1);
  ::close(fd);
  set_latency_critical_priority(0);
}
