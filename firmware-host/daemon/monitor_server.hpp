#pragma once
// The operators' monitor: an HTTP server (cpp-httplib) with the live page, the toon MJPEG
// stream, server-sent pose events, the JSON API and Prometheus metrics.
//
//   GET  /                 the monitor page (embedded)
//   GET  /stream.mjpeg     multipart/x-mixed-replace JPEG toon frames
//   GET  /events           text/event-stream: "skeleton" once, then "pose" per frame
//   GET  /api/status       devices, queues, latency, lookahead, take
//   GET  /api/params       live parameters + their schema
//   PUT  /api/params       partial update (bearer token), JSON object of dotted keys
//   GET  /api/takes        the recorder's takes
//   POST /api/takes        start a take {"name": optional} (bearer token)
//   POST /api/takes/stop   stop the current take (bearer token)
//   GET  /api/clock        the daemon's CLOCK_MONOTONIC, for the page's delay display
//   GET  /metrics          Prometheus text format
//
// Every state-changing request needs "Authorization: Bearer TOKEN" (constant-time compare).
// Request bodies are limited; errors are JSON {"error": "..."} with a 4xx code. Streaming
// clients are bounded (503 beyond) and each has its own small drop-oldest buffer.
// Connections go through a ConnectionGate (connection_gate.hpp): bounded per client address and
// in total, a deadline per request, limited heads; a worker sees a request only once all of it
// arrived. A request whose Host is not a name of this monitor gets 421 (DNS rebinding); every
// response forbids framing.
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/common/error.hpp"
#include "firmware-host/daemon/broadcaster.hpp"
#include "firmware-host/daemon/latency_stats.hpp"

namespace toonstage::host {

struct MonitorOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;  // 0 = any free port
  std::string token;
  std::string stage_name = "stage";
  std::size_t max_clients = 16;
  std::size_t client_buffer = 4;
  std::size_t max_request_bytes = 16384;
  // Host header values accepted besides the built-in ones (the bind address, localhost,
  // 127.0.0.1, ::1, this machine's hostname; with a wildcard bind, its interface addresses).
  std::vector<std::string> allowed_hosts;
  std::size_t max_connections = 128;
  std::size_t max_connections_per_client = 32;
  std::size_t max_header_bytes = 8192;
  std::size_t max_headers = 64;
  std::chrono::milliseconds request_timeout{5000};
};

// What the server asks the daemon for. Each may be empty (the endpoint then answers 503).
struct MonitorHandlers {
  std::function<nlohmann::json()> status;
  std::function<std::string()> metrics;
  std::function<nlohmann::json()> params;
  // Validates and applies; false + message on a rejected patch (answered 422).
  std::function<bool(const nlohmann::json&, std::string*)> set_params;
  std::function<Status(const std::string& name, nlohmann::json* out)> start_take;
  std::function<Status(nlohmann::json* out)> stop_take;
  std::function<nlohmann::json()> takes;
  // The first event a new /events client gets (skeleton topology), or "" for none.
  std::function<std::string()> skeleton_json;
  // Joint edits (paper §5): GET /api/edits, POST /api/edits, DELETE /api/edits, GET
  // /api/edits.yaml.
  std::function<nlohmann::json()> edits;
  std::function<Status(const nlohmann::json&, nlohmann::json* out)> add_edit;
  std::function<void()> clear_edits;
  std::function<std::string()> edits_yaml;
};

struct MonitorCounters {
  std::size_t mjpeg_clients = 0, sse_clients = 0;
  std::uint64_t mjpeg_frames = 0, sse_events = 0;
  std::uint64_t client_drops = 0;  // frames/events a slow client never got
  std::uint64_t rejected_clients = 0;
  std::uint64_t requests = 0, unauthorized = 0, bad_requests = 0;
  std::uint64_t wrong_host = 0;  // answered 421
  std::size_t open_connections = 0;
  // Refused at a connection bound, closed to make room, past the request deadline, or a head
  // or body over its limit (connection_gate.hpp).
  std::uint64_t refused_connections = 0, evicted_connections = 0, timed_out_requests = 0,
                rejected_requests = 0;
};

class MonitorServer {
 public:
  MonitorServer(MonitorOptions options, MonitorHandlers handlers);
  ~MonitorServer();
  MonitorServer(const MonitorServer&) = delete;
  MonitorServer& operator=(const MonitorServer&) = delete;

  // Binds and starts serving on a thread of its own. Warns when the address is not loopback.
  Status start();
  void stop();
  int port() const { return port_; }
  const std::string& bind_address() const { return options_.bind; }

  // One encoded toon frame (JPEG bytes). Builds the multipart part once for all clients.
  // `due_ns` > 0: the instant the frame could have been shown at the earliest (capture + the toon
  // path's lookahead); the time from there to the frame's last byte written to a client's
  // socket is kept (toon_write_latency).
  void publish_jpeg(const std::string& jpeg, std::int64_t due_ns = 0);
  // One server-sent event; `json` must be a single line. `origin_ns` > 0: the instant the event
  // answers (a pose: the host receipt of the marker packet that released it); the time from
  // there to the event written to a client's socket is kept (event_write_latency).
  void publish_event(const char* event, const std::string& json, std::int64_t origin_ns = 0);

  MonitorCounters counters() const;
  // Per delivery to a client: origin -> the bytes accepted by its socket (the write returned).
  LatencySummary event_write_latency() const;
  LatencySummary toon_write_latency() const;

 private:
  struct Impl;
  MonitorOptions options_;
  MonitorHandlers handlers_;
  std::unique_ptr<Impl> impl_;
  bool started_ = false;
  int port_ = 0;
};

// The embedded monitor page (HTML + JS).
const std::string& monitor_page_html();

}  // namespace toonstage::host
