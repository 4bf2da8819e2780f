// toonstage_latency: the end-to-end latency harness of issue 9 ("measured, not claimed").
//
// It attaches to a running toonstaged whose simulated performer carries a test event
// (performer.step_m: the root jumps by H metres along x and back, with edges at marker frames
// k*S, S = round(step_interval_s * rate)), finds each edge in the outputs a client sees, and
// reports capture-to-output delays per path:
//
//   pose path: the SSE /events stream. An edge is found when the root's x in a pose message has
//     moved by more than H/2 from its value D = L+4 frames earlier (the cartoon filter's
//     anticipation and overshoot stay well inside H/2). Delay = the harness's receipt of that
//     message - the capture stamp of the edge frame.
//   toon path: the /stream.mjpeg stream. Each JPEG is decoded (1/4 size, grey), the centroid of
//     the non-background pixels is tracked, and an edge is found when it moved by more than
//     --toon-threshold-px from the frame two before. Delay = receipt of the last byte of that
//     JPEG - capture time of the most recent scheduled edge of the same direction. "Beyond L"
//     subtracts the toon path's own lookahead, as its SSE `toon` events report it: the skeletal
//     filter's L plus the cage filter's window.
//   added (pose): for every pose message n, receipt by the harness - the daemon's host-receipt
//     stamp of frame n+L (the marker frame whose arrival let the filter emit n): what the daemon
//     plus the local socket add beyond the lookahead, "marker packet in -> pose JSON out".
//
// Clocks: every figure is CLOCK_MONOTONIC of this host, read by the daemon (stamps) and by the
// harness (receipts); both processes run on the same machine, so no offset is involved.
// Capture time of the simulated source is its scheduled exposure time (t0 + i/rate); the
// source thread's wake-up lateness is therefore *included* in capture-to-output figures and
// *excluded* from "added" (which starts at host receipt).
//
// Phases: --phase review:60 --phase live:60 ... Each switches the live filter mode through
// PUT /api/params (bearer token from --token-file), waits --settle-s, then measures.
// --stall-client opens one /stream.mjpeg connection that never reads (a stalled operator
// browser). Results: a JSON document (--out) and a short text summary on stdout.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/common/thread_priority.hpp"

// Last: it pulls in <resolv.h> (see firmware-host/daemon/monitor_server.cpp).
#include <httplib.h>

namespace {

using Nanos = std::int64_t;

Nanos now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<Nanos>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Options {
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string token_file;
  double rate_hz = 120;
  double step_m = 1.6;
  double step_interval_s = 0.5;
  double render_fps = 30;
  double toon_threshold_px = 120;
  double settle_s = 2.0;
  double window_s = 60;
  bool stall_client = false;
  bool toon = true;
  bool verbose = false;
  std::vector<std::string> phases;
  std::string out;
};

// Percentiles by nearest rank over all samples (no window): what the trials gave.
struct Summary {
  std::size_t n = 0;
  double p50 = 0, p99 = 0, p999 = 0, max = 0, mean = 0;
};
Summary summarise(std::vector<double> v) {
  Summary s;
  s.n = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto rank = [&](double q) {
    const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  };
  s.p50 = rank(0.5);
  s.p99 = rank(0.99);
  s.p999 = rank(0.999);
  s.max = v.back();
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  return s;
}
nlohmann::json to_json(const Summary& s) {
  return {{"n", s.n},          {"p50_ms", s.p50}, {"p99_ms", s.p99},
          {"p999_ms", s.p999}, {"max_ms", s.max}, {"mean_ms", s.mean}};
}

// The hops of "added beyond L", between consecutive stamps of the releasing marker frame m and
// the pose m-L it released.
constexpr const char* kPoseHops[] = {
    "receipt(m) -> synchronised(m): hub receive thread to the pose thread",
    "synchronised(m) -> filtered(m-L): solve + filter",
    "filtered -> solved: stretch",
    "solved -> sent: pose output (JSON)",
    "sent -> client: broadcaster, SSE worker, loopback socket, harness read",
};
constexpr std::size_t kPoseHopCount = std::size(kPoseHops);

struct PhaseData {
  std::string mode;
  double seconds = 0;
  double lookahead_ms = -1;       // as the pose messages report it
  double toon_lookahead_ms = -1;  // as the toon events report it: L plus the cage filter's
  std::vector<double> pose_delay_ms, toon_delay_ms, added_ms;
  std::vector<double> hop_ms[kPoseHopCount];
  nlohmann::json daemon_monitor;  // /api/status "monitor" at the end of the phase
  std::vector<std::pair<double, double>> toon_by_time;  // (seconds into the phase, delay ms)
  std::map<int, int> pose_frame_offset;                 // detected frame - edge frame
  std::uint64_t pose_messages = 0, pose_gaps = 0, jpegs = 0, edges_expected = 0;
  std::uint64_t toon_suspect = 0;  // detections further than S frames from their edge
  Nanos start = 0;
};

// Shared between the reader threads and the phase controller.
struct State {
  std::mutex mutex;
  std::vector<PhaseData> phases;
  int active = -1;  // index into phases, -1 while settling
  // Any capture stamp seen (frame, capture ns): anchors the source's schedule.
  std::optional<std::pair<std::int64_t, Nanos>> anchor;
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> pose_total{0}, jpeg_total{0};
  std::vector<std::string> missing;  // stamps a pose message lacked
};

class Harness {
 public:
  explicit Harness(Options o) : o_(std::move(o)) {
    step_frames_ = std::max<std::int64_t>(1, std::llround(o_.step_interval_s * o_.rate_hz));
    period_ns_ = static_cast<Nanos>(1e9 / o_.rate_hz);
  }

  // Capture time of marker frame `i`, from the anchor (the sim source stamps t0 + i*period).
  std::optional<Nanos> capture_of(std::int64_t i) {
    if (!st_.anchor) return std::nullopt;
    return st_.anchor->second + (i - st_.anchor->first) * period_ns_;
  }

  // ---- pose path ----------------------------------------------------------------------------
  struct PoseRec {
    Nanos capture = 0, receipt = 0, synchronised = 0, filtered = 0, solved = 0, sent = 0, recv = 0;
    double x = 0;
  };

  // A toon frame's stamps: only its lookahead is used (the toon path's L, which includes the cage
  // filter's window).
  void on_toon_event(const std::string& data) {
    double L_ms = -1;
    try {
      L_ms = nlohmann::json::parse(data).value("lookahead_ms", -1.0);
    } catch (const std::exception&) {
      return;
    }
    std::lock_guard lock(st_.mutex);
    if (st_.active >= 0) st_.phases[static_cast<std::size_t>(st_.active)].toon_lookahead_ms = L_ms;
  }

  void on_pose(const std::string& data, Nanos recv) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(data);
    } catch (const std::exception&) {
      return;
    }
    if (!j.contains("frame") || !j.contains("stamps") || !j.contains("joints") ||
        j["joints"].empty())
      return;
    const std::int64_t n = j["frame"].get<std::int64_t>();
    const auto& s = j["stamps"];
    PoseRec r;
    r.capture = s.value("capture", Nanos{0});
    r.receipt = s.value("receipt", Nanos{0});
    r.synchronised = s.value("synchronised", Nanos{0});
    r.filtered = s.value("filtered", Nanos{0});
    r.solved = s.value("solved", Nanos{0});
    r.sent = s.value("sent", Nanos{0});
    r.recv = recv;
    r.x = j["joints"][0][0].get<double>();
    const double L_ms = j.value("lookahead_ms", 0.0);
    const auto Lf = static_cast<std::int64_t>(std::llround(L_ms * 1e-3 * o_.rate_hz));
    st_.pose_total.fetch_add(1);

    std::lock_guard lock(st_.mutex);
    if (st_.missing.empty()) {
      for (const char* k : {"capture", "receipt", "synchronised", "filtered", "solved", "sent"})
        if (!s.contains(k)) st_.missing.push_back(k);
      if (st_.missing.empty()) st_.missing.push_back("");  // checked once
    }
    if (!st_.anchor && r.capture > 0) st_.anchor = {n, r.capture};
    if (last_frame_ >= 0 && n != last_frame_ + 1 && active()) phase().pose_gaps++;
    last_frame_ = n;
    poses_[n] = r;
    while (!poses_.empty() && poses_.begin()->first < n - 4 * step_frames_ - 64)
      poses_.erase(poses_.begin());
    if (!active()) {
      level_known_ = false;
      return;
    }
    PhaseData& ph = phase();
    ph.pose_messages++;
    ph.lookahead_ms = L_ms;
    // Added beyond L: this message m let the filter emit frame m-L.
    if (auto it = poses_.find(n - Lf); it != poses_.end() && r.receipt > 0) {
      const PoseRec& e = it->second;  // the pose this message's marker frame released
      ph.added_ms.push_back(static_cast<double>(e.recv - r.receipt) * 1e-6);
      // Where that time went, hop by hop (kPoseHops).
      const Nanos marks[] = {r.receipt, r.synchronised, e.filtered, e.solved, e.sent, e.recv};
      if (std::all_of(std::begin(marks), std::end(marks), [](Nanos t) { return t > 0; }))
        for (std::size_t k = 0; k + 1 < std::size(marks); ++k)
          ph.hop_ms[k].push_back(static_cast<double>(marks[k + 1] - marks[k]) * 1e-6);
    }
    // Edge detection on the root's x.
    if (!level_known_) {  // start in the level the schedule says (only the sign is used)
      level_high_ = ((n / step_frames_) % 2) == 1;
      level_known_ = true;
      next_allowed_ = n + Lf + 8;  // the reference below must not straddle an edge
      return;
    }
    if (n < next_allowed_) return;
    // The newest message at least L+4 frames older (a message the client lost must not delay
    // the detection); too old a reference (a long gap) is not trusted.
    auto ref = poses_.upper_bound(n - Lf - 4);
    if (ref == poses_.begin()) return;
    --ref;
    if (ref->first < n - Lf - 4 - step_frames_ / 4) return;
    const double d = (r.x - ref->second.x) * (o_.step_m >= 0 ? 1.0 : -1.0);
    const double h = std::abs(o_.step_m) / 2;
    if ((!level_high_ && d > h) || (level_high_ && -d > h)) {
      level_high_ = !level_high_;
      next_allowed_ = n + step_frames_ * 3 / 4;  // past any overshoot's return
      const std::int64_t edge = ((n + step_frames_ / 2) / step_frames_) * step_frames_;
      ph.pose_frame_offset[static_cast<int>(n - edge)]++;
      const auto cap =
          poses_.count(edge) ? std::optional<Nanos>(poses_[edge].capture) : capture_of(edge);
      if (cap) ph.pose_delay_ms.push_back(static_cast<double>(recv - *cap) * 1e-6);
      if (o_.verbose && cap)
        std::fprintf(stderr, "pose edge %lld found in frame %lld: %.1f ms\n",
                     static_cast<long long>(edge), static_cast<long long>(n),
                     static_cast<double>(recv - *cap) * 1e-6);
    }
  }

  void sse_reader() {
    // The harness's own wake-up is not the daemon's delay: the reader is scheduled like the
    // daemon's SSE writer (core/common/thread_priority.hpp; SCHED_FIFO when allowed), so the
    // client side adds as little as it can. The daemon's own packet -> socket figure is
    // reported beside it.
    toonstage::make_thread_latency_critical(10);
    // The daemon gives a real-time SSE writer only to a client with the bearer token (an
    // unauthenticated stream, e.g. the page's, is served by a normal thread).
    httplib::Headers auth;
    if (!o_.token_file.empty()) {
      std::ifstream in(o_.token_file);
      std::string token;
      if (in >> token) auth = {{"Authorization", "Bearer " + token}};
    }
    while (!st_.stop) {
      httplib::Client cli(o_.host, o_.port);
      cli.set_default_headers(auth);
      cli.set_tcp_nodelay(true);
      cli.set_read_timeout(5, 0);
      std::string buf;
      cli.Get("/events", [&](const char* data, std::size_t len) {
        const Nanos recv = now_ns();
        buf.append(data, len);
        std::size_t pos;
        while ((pos = buf.find("\n\n")) != std::string::npos) {
          const std::string msg = buf.substr(0, pos);
          buf.erase(0, pos + 2);
          const auto d = msg.find("data: ");
          if (d == std::string::npos) continue;
          if (msg.rfind("event: pose\n", 0) == 0) on_pose(msg.substr(d + 6), recv);
          if (msg.rfind("event: toon\n", 0) == 0) on_toon_event(msg.substr(d + 6));
        }
        return !st_.stop.load();
      });
      if (!st_.stop) std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }

  // ---- toon path ----------------------------------------------------------------------------
  void on_jpeg(const std::string& jpeg, Nanos recv) {
    st_.jpeg_total.fetch_add(1);
    const cv::Mat raw(1, static_cast<int>(jpeg.size()), CV_8UC1, const_cast<char*>(jpeg.data()));
    const cv::Mat g = cv::imdecode(raw, cv::IMREAD_REDUCED_GRAYSCALE_4);
    if (g.empty()) return;
    // Background: the median of the border row (the toon view's plain background).
    std::vector<unsigned char> border(g.ptr<unsigned char>(0), g.ptr<unsigned char>(0) + g.cols);
    std::nth_element(border.begin(), border.begin() + border.size() / 2, border.end());
    cv::Mat mask;
    cv::absdiff(g, cv::Scalar(border[border.size() / 2]), mask);
    cv::threshold(mask, mask, 30, 255, cv::THRESH_BINARY);
    const cv::Moments m = cv::moments(mask, true);
    if (m.m00 < 50) return;                 // performer not in view
    const double cx = 4.0 * m.m10 / m.m00;  // full-resolution pixels

    std::lock_guard lock(st_.mutex);
    toon_hist_.push_back(cx);
    if (toon_hist_.size() > 3) toon_hist_.pop_front();
    if (!active()) {
      toon_level_known_ = false;
      return;
    }
    PhaseData& ph = phase();
    ph.jpegs++;
    if (!toon_level_known_ || toon_hist_.size() < 3) {
      if (!level_known_) return;
      // Start in the level the pose path shows now (it runs ahead of the toon view; a wrong
      // guess only costs the first edge).
      toon_level_high_ = level_high_;
      toon_level_known_ = true;
      toon_next_allowed_ = recv + static_cast<Nanos>(o_.step_interval_s * 0.5e9);
      return;
    }
    if (recv < toon_next_allowed_) return;
    const double d = (cx - toon_hist_.front()) * (o_.step_m >= 0 ? 1.0 : -1.0);
    if ((!toon_level_high_ && d > o_.toon_threshold_px) ||
        (toon_level_high_ && -d > o_.toon_threshold_px)) {
      toon_level_high_ = !toon_level_high_;
      toon_next_allowed_ = recv + static_cast<Nanos>(o_.step_interval_s * 0.75e9);
      if (!st_.anchor) return;
      // The latest scheduled edge of this direction captured before now (rising edges at
      // odd multiples of S, falling at even ones).
      const std::int64_t newest = st_.anchor->first + (recv - st_.anchor->second) / period_ns_;
      std::int64_t k = newest / step_frames_;
      const bool rising = toon_level_high_;
      if (((k % 2) == 1) != rising) --k;
      const std::int64_t edge = k * step_frames_;
      const auto cap = capture_of(edge);
      if (!cap) return;
      const double ms = static_cast<double>(recv - *cap) * 1e-6;
      if (ms > o_.step_interval_s * 1e3) ph.toon_suspect++;
      if (o_.verbose)
        std::fprintf(stderr, "toon edge %lld %s: %.1f ms (centroid %.0f -> %.0f px)\n",
                     static_cast<long long>(edge), rising ? "rising" : "falling", ms,
                     toon_hist_.front(), cx);
      ph.toon_delay_ms.push_back(ms);
      ph.toon_by_time.emplace_back(static_cast<double>(recv - ph.start) * 1e-9, ms);
    }
  }

  void mjpeg_reader() {
    while (!st_.stop) {
      httplib::Client cli(o_.host, o_.port);
      cli.set_tcp_nodelay(true);
      cli.set_read_timeout(5, 0);
      std::string buf;
      cli.Get("/stream.mjpeg", [&](const char* data, std::size_t len) {
        buf.append(data, len);
        while (true) {
          const auto h = buf.find("Content-Length: ");
          if (h == std::string::npos) break;
          const auto e = buf.find("\r\n\r\n", h);
          if (e == std::string::npos) break;
          const std::size_t n = std::stoul(buf.substr(h + 16, e - h - 16));
          if (n > (64u << 20)) {  // not a frame we can trust: resynchronise
            buf.clear();
            break;
          }
          if (buf.size() < e + 4 + n) break;
          const Nanos recv = now_ns();  // the frame's last byte is here
          on_jpeg(buf.substr(e + 4, n), recv);
          buf.erase(0, e + 4 + n);
        }
        return !st_.stop.load();
      });
      if (!st_.stop) std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }

  // A client that asks for the MJPEG stream and never reads: its socket buffers fill and the
  // daemon must drop its frames, not slow anyone else down.
  int open_stalled_client() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return -1;
    int small = 4096;
    ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(o_.port));
    ::inet_pton(AF_INET, o_.host.c_str(), &a.sin_addr);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd);
      return -1;
    }
    const std::string req = "GET /stream.mjpeg HTTP/1.1\r\nHost: " + o_.host + "\r\n\r\n";
    if (::send(fd, req.data(), req.size(), 0) < 0) {
      ::close(fd);
      return -1;
    }
    return fd;
  }

  bool set_mode(const std::string& mode, std::string* err) {
    std::ifstream in(o_.token_file);
    std::string token;
    in >> token;
    httplib::Client cli(o_.host, o_.port);
    cli.set_tcp_nodelay(true);
    const httplib::Headers h{{"Authorization", "Bearer " + token}};
    const auto res =
        cli.Put("/api/params", h, nlohmann::json{{"filter.mode", mode}}.dump(), "application/json");
    if (!res || res->status != 200) {
      *err = res ? std::to_string(res->status) + " " + res->body : "no answer";
      return false;
    }
    return true;
  }

  int run() {
    std::vector<std::pair<std::string, double>> plan;
    for (const auto& p : o_.phases) {
      const auto c = p.find(':');
      if (c == std::string::npos) {
        std::fprintf(stderr, "--phase MODE:SECONDS, got '%s'\n", p.c_str());
        return 2;
      }
      plan.emplace_back(p.substr(0, c), std::stod(p.substr(c + 1)));
    }
    int stalled = -1;
    if (o_.stall_client) {
      stalled = open_stalled_client();
      if (stalled < 0) std::fprintf(stderr, "stalled client: could not connect\n");
    }
    std::thread sse([this] { sse_reader(); });
    std::thread mjpeg;
    if (o_.toon) mjpeg = std::thread([this] { mjpeg_reader(); });
    for (const auto& [mode, secs] : plan) {
      {
        std::lock_guard lock(st_.mutex);
        st_.active = -1;  // nothing measured across a switch
      }
      std::string err;
      if (!set_mode(mode, &err)) {
        std::fprintf(stderr, "PUT /api/params filter.mode=%s: %s\n", mode.c_str(), err.c_str());
        st_.stop = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::duration<double>(o_.settle_s));
      {
        std::lock_guard lock(st_.mutex);
        PhaseData d;
        d.mode = mode;
        d.seconds = secs;
        d.start = now_ns();
        st_.phases.push_back(d);
        st_.active = static_cast<int>(st_.phases.size()) - 1;
      }
      std::fprintf(stderr, "phase %s: %.0f s\n", mode.c_str(), secs);
      std::this_thread::sleep_for(std::chrono::duration<double>(secs));
      // The daemon's own view of the same phase: packet -> socket write (its last 4096
      // deliveries), without this harness's wake-up and read.
      httplib::Client cli(o_.host, o_.port);
      cli.set_tcp_nodelay(true);
      if (auto r = cli.Get("/api/status"); r && r->status == 200) {
        const auto j = nlohmann::json::parse(r->body, nullptr, false);
        std::lock_guard lock(st_.mutex);
        if (j.is_object() && j.contains("monitor")) st_.phases.back().daemon_monitor = j["monitor"];
      }
    }
    {
      std::lock_guard lock(st_.mutex);
      st_.active = -1;
    }
    // Daemon-side figures at the end of the run, for comparison and to check the exports.
    nlohmann::json status, daemon_checks;
    std::string metrics;
    {
      httplib::Client cli(o_.host, o_.port);
      cli.set_tcp_nodelay(true);
      if (auto r = cli.Get("/api/status"); r && r->status == 200)
        status = nlohmann::json::parse(r->body, nullptr, false);
      if (auto r = cli.Get("/metrics"); r && r->status == 200) metrics = r->body;
    }
    st_.stop = true;
    sse.join();
    if (mjpeg.joinable()) mjpeg.join();
    if (stalled >= 0) ::close(stalled);
    return report(status, metrics);
  }

  int report(const nlohmann::json& status, const std::string& metrics) {
    nlohmann::json out;
    out["clock"] = "CLOCK_MONOTONIC (daemon stamps and harness receipts, same host)";
    out["rate_hz"] = o_.rate_hz;
    out["step_m"] = o_.step_m;
    out["step_frames"] = step_frames_;
    out["render_fps"] = o_.render_fps;
    out["stalled_client"] = o_.stall_client;
    bool ok = true;
    std::printf("rate %.0f Hz, step %.2f m every %lld frames%s\n", o_.rate_hz, o_.step_m,
                static_cast<long long>(step_frames_), o_.stall_client ? ", 1 stalled client" : "");
    for (auto& ph : st_.phases) {
      nlohmann::json p;
      const Summary pose = summarise(ph.pose_delay_ms), toon = summarise(ph.toon_delay_ms),
                    added = summarise(ph.added_ms);
      // Beyond the toon path's own lookahead (skeletal L + the cage filter's), when reported.
      const double toon_L = ph.toon_lookahead_ms >= 0 ? ph.toon_lookahead_ms : ph.lookahead_ms;
      std::vector<double> toon_beyond;
      for (double d : ph.toon_delay_ms) toon_beyond.push_back(d - toon_L);
      const Summary tb = summarise(toon_beyond);
      ph.edges_expected = static_cast<std::uint64_t>(ph.seconds * o_.rate_hz) /
                          static_cast<std::uint64_t>(step_frames_);
      p["mode"] = ph.mode;
      p["seconds"] = ph.seconds;
      p["lookahead_ms"] = ph.lookahead_ms;
      p["pose_capture_to_client"] = to_json(pose);
      p["pose_added_beyond_L"] = to_json(added);
      p["toon_lookahead_ms"] = toon_L;
      p["toon_capture_to_client"] = to_json(toon);
      p["toon_beyond_L"] = to_json(tb);
      p["edges_expected"] = ph.edges_expected;
      p["pose_messages"] = ph.pose_messages;
      p["pose_gaps"] = ph.pose_gaps;
      p["jpegs"] = ph.jpegs;
      p["toon_suspect"] = ph.toon_suspect;
      nlohmann::json off = nlohmann::json::object();
      for (const auto& [k, v] : ph.pose_frame_offset) off[std::to_string(k)] = v;
      p["pose_detected_frame_minus_edge"] = off;
      // The toon figure over time (the long run: it must not grow).
      nlohmann::json windows = nlohmann::json::array();
      for (double w0 = 0; w0 < ph.seconds; w0 += o_.window_s) {
        std::vector<double> v;
        for (const auto& [t, d] : ph.toon_by_time)
          if (t >= w0 && t < w0 + o_.window_s) v.push_back(d - toon_L);
        windows.push_back({{"from_s", w0}, {"beyond_L", to_json(summarise(v))}});
      }
      p["toon_beyond_L_windows"] = windows;
      nlohmann::json hops = nlohmann::json::array();
      for (std::size_t k = 0; k < kPoseHopCount; ++k)
        hops.push_back({{"hop", kPoseHops[k]}, {"ms", to_json(summarise(ph.hop_ms[k]))}});
      p["pose_added_hops"] = hops;
      p["daemon_monitor"] = ph.daemon_monitor;
      out["phases"].push_back(p);
      std::printf(
          "%-6s L=%6.1f ms | pose capture->client p50 %6.1f p99 %6.1f p99.9 %6.1f ms (n=%zu) | "
          "added beyond L p50 %.3f p99 %.3f p99.9 %.3f ms (n=%zu) | toon capture->client "
          "p50 %6.1f p99 %6.1f p99.9 %6.1f ms, beyond its L %.1f ms: p50 %5.1f p99 %5.1f ms "
          "(n=%zu) "
          "| gaps %llu\n",
          ph.mode.c_str(), ph.lookahead_ms, pose.p50, pose.p99, pose.p999, pose.n, added.p50,
          added.p99, added.p999, added.n, toon.p50, toon.p99, toon.p999, toon_L, tb.p50, tb.p99,
          toon.n, static_cast<unsigned long long>(ph.pose_gaps));
      if (ph.daemon_monitor.contains("pose_packet_to_socket")) {
        const auto& a = ph.daemon_monitor["pose_packet_to_socket"];
        const auto& b = ph.daemon_monitor["toon_due_to_socket"];
        std::printf(
            "    daemon: pose packet -> socket p50 %.3f p99 %.3f p99.9 %.3f ms (n=%llu) | toon "
            "capture+L -> socket p50 %.1f p99 %.1f ms (n=%llu)\n",
            a.value("p50_ms", 0.0), a.value("p99_ms", 0.0), a.value("p999_ms", 0.0),
            a.value("count", 0ull), b.value("p50_ms", 0.0), b.value("p99_ms", 0.0),
            b.value("count", 0ull));
      }
      for (std::size_t k = 0; k < kPoseHopCount; ++k) {
        const Summary h = summarise(ph.hop_ms[k]);
        std::printf("    hop %-72s p50 %.3f p99 %.3f p99.9 %.3f ms\n", kPoseHops[k], h.p50, h.p99,
                    h.p999);
      }
      if (pose.n < ph.edges_expected * 9 / 10) {
        std::printf("  WARNING: found %zu of %llu pose edges\n", pose.n,
                    static_cast<unsigned long long>(ph.edges_expected));
        ok = false;
      }
      if (o_.toon && toon.n < ph.edges_expected * 9 / 10) {
        std::printf("  WARNING: found %zu of %llu toon edges\n", toon.n,
                    static_cast<unsigned long long>(ph.edges_expected));
        ok = false;
      }
    }
    // What the daemon itself exports (issue 9's other half), checked and kept.
    nlohmann::json checks;
    std::string missing;
    for (const auto& m : st_.missing) missing += m.empty() ? "" : m + " ";
    checks["sse_stamps_missing"] = missing;
    checks["status_has_lookahead"] = status.contains("lookahead_ms");
    bool quantiles = status.contains("stages") && !status["stages"].empty();
    if (quantiles)
      for (const auto& s : status["stages"])
        quantiles =
            quantiles && s.contains("p50_ms") && s.contains("p99_ms") && s.contains("p999_ms");
    checks["status_stages_have_p50_p99_p999"] = quantiles;
    checks["metrics_has_quantiles"] = metrics.find("quantile=\"0.999\"") != std::string::npos;
    checks["metrics_has_lookahead"] =
        metrics.find("toonstage_filter_lookahead_seconds") != std::string::npos;
    out["daemon_checks"] = checks;
    if (status.contains("stages")) out["daemon_stages"] = status["stages"];
    std::printf("daemon exports: %s\n", checks.dump().c_str());
    if (!o_.out.empty()) {
      std::ofstream f(o_.out);
      f << out.dump(2) << "\n";
    }
    return ok ? 0 : 1;
  }

 private:
  bool active() const { return st_.active >= 0; }
  PhaseData& phase() { return st_.phases[static_cast<std::size_t>(st_.active)]; }

  Options o_;
  State st_;
  std::int64_t step_frames_ = 1;
  Nanos period_ns_ = 1;
  // Pose path state (under st_.mutex).
  std::map<std::int64_t, PoseRec> poses_;
  std::int64_t last_frame_ = -1, next_allowed_ = 0;
  bool level_known_ = false, level_high_ = false;
  // Toon path state (under st_.mutex).
  std::deque<double> toon_hist_;
  bool toon_level_known_ = false, toon_level_high_ = false;
  Nanos toon_next_allowed_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"toonstage_latency: capture-to-output latency of a running toonstaged"};
  app.add_option("--host", o.host);
  app.add_option("--port", o.port)->required();
  app.add_option("--token-file", o.token_file, "the daemon's bearer token (STATE/token)")
      ->required();
  app.add_option("--rate", o.rate_hz, "markers.rate_hz of the daemon")->required();
  app.add_option("--step-m", o.step_m, "performer.step_m of the daemon");
  app.add_option("--step-interval", o.step_interval_s, "performer.step_interval_s");
  app.add_option("--render-fps", o.render_fps, "render.fps of the daemon");
  app.add_option("--toon-threshold-px", o.toon_threshold_px,
                 "centroid jump (full-resolution px) that counts as the step in a toon frame");
  app.add_option("--settle", o.settle_s, "seconds after a mode switch before measuring");
  app.add_option("--window", o.window_s, "seconds per window of the toon figure over time");
  app.add_option("--phase", o.phases, "MODE:SECONDS, repeatable (review, live)")->required();
  app.add_flag("--stall-client", o.stall_client, "keep one MJPEG client that never reads");
  app.add_flag("!--no-toon", o.toon, "measure the pose path only");
  app.add_flag("-v,--verbose", o.verbose, "print every detected edge");
  app.add_option("--out", o.out, "write the results as JSON here");
  CLI11_PARSE(app, argc, argv);
  Harness h(o);
  return h.run();
}
