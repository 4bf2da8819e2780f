#pragma once
// The monitor's front door: accepts TCP connections itself and admits a request to a worker only
// once all of it (head and body) has arrived, within limits. An unauthenticated client can then
// hold at most an fd and a small buffer, never a worker thread:
//   - connections are bounded per client address and in total (at the total, the oldest
//     connection still sending its request makes room; beyond the per-address bound a new one is
//     answered 503 and closed at once);
//   - a request has one deadline from its accept (not a timeout per read, which a client sending
//     a byte every few seconds renews for ever): 408 and closed when it passes;
//   - the head is limited in bytes and header lines (431), the body by Content-Length (413;
//     a chunked request body is refused with 411).
// One thread runs the accept loop and every connection still arriving (epoll); a fixed pool of
// workers serves admitted requests, one request per connection (no keep-alive: a second request
// on a kept connection would be read by a worker again, slowly). cpp-httplib 0.11's own
// listener cannot do this (it accepts without the peer's address, queues every connection for a
// worker without bound, and reads with a timeout per read); docs/architecture.md, Monitor.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/common/error.hpp"

namespace toonstage::host {

struct GateLimits {
  std::size_t max_connections = 128;
  std::size_t max_connections_per_client = 32;
  std::size_t max_header_bytes = 8192;  // request line + headers + the blank line
  std::size_t max_headers = 64;
  std::size_t max_body_bytes = 16384;
  std::chrono::milliseconds request_timeout{5000};  // accept -> the whole request received
};

struct GateCounters {
  std::size_t open_connections = 0;
  std::uint64_t accepted = 0;
  std::uint64_t refused = 0;    // over the per-client or total bound
  std::uint64_t evicted = 0;    // an unfinished request closed to make room at the total bound
  std::uint64_t timed_out = 0;  // the request deadline passed
  std::uint64_t rejected = 0;   // 431 / 413 / 411 / 400 from the gate
};

class ConnectionGate {
 public:
  // One admitted connection: its whole request is in `request`. Closed (and its slot released)
  // when destroyed.
  struct Connection {
    ~Connection();
    int fd = -1;
    std::string peer;
    int peer_port = 0;
    std::string request;
    std::chrono::steady_clock::time_point accepted;
    ConnectionGate* gate = nullptr;
  };
  using Serve = std::function<void(Connection&)>;

  ConnectionGate(GateLimits limits, std::size_t workers, Serve serve);
  ~ConnectionGate();
  ConnectionGate(const ConnectionGate&) = delete;
  ConnectionGate& operator=(const ConnectionGate&) = delete;

  // Binds host:port (0: any free port) and listens; start() then runs the threads.
  Status bind(const std::string& host, int port);
  int port() const { return port_; }
  int listen_fd() const { return listen_fd_; }
  void start();
  // Closes every connection still arriving and joins the threads; the serve callbacks running
  // must return on their own (the server ends its streams first).
  void stop();

  GateCounters counters() const;

 private:
  struct Pending;
  void run_gate();
  void run_worker();
  void release(const std::string& peer);
  void accept_all();
  // Reads what arrived; true when the connection is done with (admitted or dropped).
  bool on_readable(Pending& p);
  void drop(Pending& p);

  GateLimits limits_;
  std::size_t worker_count_;
  Serve serve_;
  int listen_fd_ = -1, epoll_fd_ = -1, wake_fd_ = -1;
  int port_ = 0;
  std::thread gate_thread_;
  std::vector<std::thread> workers_;
  bool running_ = false;

  // Gate thread only: connections still arriving, oldest first.
  std::vector<std::unique_ptr<Pending>> pending_;

  mutable std::mutex mutex_;  // slots, counters, the admitted queue
  std::condition_variable admitted_cv_;
  std::deque<std::unique_ptr<Connection>> admitted_;
  std::map<std::string, std::size_t> per_client_;
  std::size_t open_ = 0;
  bool stopping_ = false;
  GateCounters counters_;
};

}  // namespace toonstage::host
