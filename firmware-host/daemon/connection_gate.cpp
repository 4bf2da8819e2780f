#include "firmware-host/daemon/connection_gate.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "core/common/log.hpp"

namespace toonstage::host {

namespace {

using Clock = std::chrono::steady_clock;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string peer_address(const sockaddr_storage& ss, int* port) {
  char buf[INET6_ADDRSTRLEN] = {};
  *port = 0;
  if (ss.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&ss);
    ::inet_ntop(AF_INET, &a->sin_addr, buf, sizeof buf);
    *port = ntohs(a->sin_port);
  } else if (ss.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&ss);
    ::inet_ntop(AF_INET6, &a->sin6_addr, buf, sizeof buf);
    *port = ntohs(a->sin6_port);
  }
  std::string s = buf;
  if (s.rfind("::ffff:", 0) == 0 && s.find('.') != std::string::npos) s.erase(0, 7);
  return s;
}

// Reads what is left to read without blocking, so closing does not reset the connection (and
// lose the reply) for bytes the client sent that were never read.
void drain(int fd) {
  char buf[4096];
  for (int i = 0; i < 16 && ::recv(fd, buf, sizeof buf, MSG_DONTWAIT) > 0; ++i) {
  }
}

// A short complete answer from the gate itself, best effort (the socket is non-blocking), then
// the connection is closed.
void reply_and_close(int fd, int status, const char* reason, const std::string& message) {
  const std::string body = "{\"error\":\"" + message + "\"}";
  std::string r =
      "HTTP/1.1 " + std::to_string(status) + " " + reason +
      "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
      "\r\nConnection: close\r\nCache-Control: no-store\r\n"
      "X-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\n"
      "Content-Security-Policy: frame-ancestors 'none'\r\n\r\n" +
      body;
  drain(fd);
  [[maybe_unused]] const ssize_t n = ::send(fd, r.data(), r.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  ::shutdown(fd, SHUT_WR);
  drain(fd);
  ::close(fd);
}

// The value of header `name` (lower case, with the colon) in `head`, or npos-marked absence.
bool header_value(const std::string& head_lower, const std::string& name, std::string* value) {
  std::size_t pos = 0;
  const std::string key = "\n" + name;
  if ((pos = head_lower.find(key)) == std::string::npos) return false;
  std::size_t b = pos + key.size();
  std::size_t e = head_lower.find('\n', b);
  if (e == std::string::npos) e = head_lower.size();
  while (b < e && (head_lower[b] == ' ' || head_lower[b] == '\t')) ++b;
  while (e > b && (head_lower[e - 1] == '\r' || head_lower[e - 1] == ' ')) --e;
  *value = head_lower.substr(b, e - b);
  return true;
}

}  // namespace

struct ConnectionGate::Pending {
  int fd = -1;
  std::string peer;
  int peer_port = 0;
  std::string buf;
  Clock::time_point accepted, deadline;
  std::size_t head_end = 0, body = 0;
  bool expect_continue = false;
  bool released = false;  // its slot was given back, or handed to an admitted Connection
};

ConnectionGate::Connection::~Connection() {
  if (fd >= 0) {
    ::shutdown(fd, SHUT_WR);
    drain(fd);
    ::close(fd);
  }
  if (gate) gate->release(peer);
}

ConnectionGate::ConnectionGate(GateLimits limits, std::size_t workers, Serve serve)
    : limits_(limits), worker_count_(std::max<std::size_t>(workers, 1)), serve_(std::move(serve)) {}

ConnectionGate::~ConnectionGate() {
  stop();
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

Status ConnectionGate::bind(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  if (::getaddrinfo(host.empty() ? nullptr : host.c_str(), service.c_str(), &hints, &res) != 0 ||
      !res) {
    return {Status::Code::kBusy, "cannot bind " + host + ": not an address of this machine"};
  }
  Status st = Status::ok();
  for (addrinfo* ai = res; ai; ai = ai->ai_next) {
    const int fd =
        ::socket(ai->ai_family, ai->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, ai->ai_protocol);
    if (fd < 0) continue;
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(fd, ai->ai_addr, ai->ai_addrlen) != 0 || ::listen(fd, 128) != 0) {
      st = {Status::Code::kBusy, "cannot bind " + host + ":" + service + ": " +
                                     std::strerror(errno) +
                                     " (in use, or not an address of this machine)"};
      ::close(fd);
      continue;
    }
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&ss), &len);
    peer_address(ss, &port_);
    listen_fd_ = fd;
    st = Status::ok();
    break;
  }
  ::freeaddrinfo(res);
  if (listen_fd_ < 0 && st) st = {Status::Code::kBusy, "cannot bind " + host + ":" + service};
  return st;
}

void ConnectionGate::start() {
  if (running_ || listen_fd_ < 0) return;
  epoll_fd_ = ::epoll_create1(EPOLL_CLOEXEC);
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.ptr = nullptr;  // the listening socket
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, listen_fd_, &ev);
  ev.data.ptr = this;  // the wake-up
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, wake_fd_, &ev);
  running_ = true;
  for (std::size_t i = 0; i < worker_count_; ++i) workers_.emplace_back([this] { run_worker(); });
  gate_thread_ = std::thread([this] { run_gate(); });
}

void ConnectionGate::stop() {
  if (!running_) return;
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t w = ::write(wake_fd_, &one, sizeof one);
  gate_thread_.join();
  admitted_cv_.notify_all();
  for (auto& t : workers_) t.join();
  workers_.clear();
  std::deque<std::unique_ptr<Connection>> left;
  {
    std::lock_guard lock(mutex_);
    left.swap(admitted_);
  }
  left.clear();
  ::close(epoll_fd_);
  ::close(wake_fd_);
  epoll_fd_ = wake_fd_ = -1;
  running_ = false;
}

GateCounters ConnectionGate::counters() const {
  std::lock_guard lock(mutex_);
  GateCounters c = counters_;
  c.open_connections = open_;
  return c;
}

void ConnectionGate::release(const std::string& peer) {
  std::lock_guard lock(mutex_);
  auto it = per_client_.find(peer);
  if (it != per_client_.end() && --it->second == 0) per_client_.erase(it);
  if (open_ > 0) --open_;
}

void ConnectionGate::drop(Pending& p) {
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, p.fd, nullptr);
  if (p.fd >= 0) {
    drain(p.fd);
    ::close(p.fd);
  }
  p.fd = -1;
  if (!p.released) release(p.peer);
  p.released = true;
}

void ConnectionGate::run_gate() {
  std::vector<epoll_event> events(64);
  for (;;) {
    int timeout_ms = -1;
    if (!pending_.empty()) {
      const auto left = pending_.front()->deadline - Clock::now();
      timeout_ms = static_cast<int>(
          std::max<std::int64_t>(0, std::chrono::ceil<std::chrono::milliseconds>(left).count()));
    }
    const int n =
        ::epoll_wait(epoll_fd_, events.data(), static_cast<int>(events.size()), timeout_ms);
    {
      std::lock_guard lock(mutex_);
      if (stopping_) break;
    }
    // A connection finished with (fd -1) stays in pending_ until the end of the turn, so an
    // event later in this batch never points at a freed one.
    for (int i = 0; i < n; ++i) {
      void* tag = events[static_cast<std::size_t>(i)].data.ptr;
      if (tag == nullptr) {
        accept_all();
      } else if (tag != this) {
        on_readable(*static_cast<Pending*>(tag));
      }
    }
    // Past the deadline: 408 when part of a request came, else closed quietly (an idle or
    // speculative connection).
    const auto now = Clock::now();
    for (auto& p : pending_) {
      if (p->fd < 0 || p->deadline > now) continue;
      {
        std::lock_guard lock(mutex_);
        ++counters_.timed_out;
      }
      ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, p->fd, nullptr);
      if (!p->buf.empty()) {
        reply_and_close(p->fd, 408, "Request Timeout", "the whole request must arrive in time");
        p->fd = -1;
      }
      drop(*p);
    }
    std::erase_if(pending_, [](const std::unique_ptr<Pending>& p) { return p->fd < 0; });
  }
  for (auto& p : pending_) drop(*p);
  pending_.clear();
}

void ConnectionGate::accept_all() {
  for (;;) {
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    const int fd =
        ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&ss), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno == EMFILE || errno == ENFILE) {
        // Out of descriptors: the oldest unfinished request makes room.
        auto it = std::find_if(pending_.begin(), pending_.end(),
                               [](const std::unique_ptr<Pending>& p) { return p->fd >= 0; });
        if (it != pending_.end()) {
          drop(**it);
          continue;
        }
      }
      return;  // EAGAIN (all accepted), or nothing to free
    }
    int port = 0;
    std::string peer = peer_address(ss, &port);
    Pending* evict = nullptr;
    bool refuse = false;
    {
      std::lock_guard lock(mutex_);
      ++counters_.accepted;
      std::size_t& mine = per_client_[peer];
      if (mine >= limits_.max_connections_per_client) {
        refuse = true;
      } else if (open_ >= limits_.max_connections) {
        // The oldest connection that is still sending its request makes room; when every slot
        // is a request being served (or a stream), the newcomer waits for one to free.
        for (auto& p : pending_) {
          if (p->fd >= 0) {
            evict = p.get();
            break;
          }
        }
        if (!evict) refuse = true;
      }
      if (refuse) {
        ++counters_.refused;
        if (mine == 0) per_client_.erase(peer);
      } else {
        ++mine;
        ++open_;
        if (evict) ++counters_.evicted;
      }
    }
    if (refuse) {
      reply_and_close(fd, 503, "Service Unavailable", "too many connections");
      continue;
    }
    if (evict) drop(*evict);
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    auto p = std::make_unique<Pending>();
    p->fd = fd;
    p->peer = std::move(peer);
    p->peer_port = port;
    p->accepted = Clock::now();
    p->deadline = p->accepted + limits_.request_timeout;
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP;
    ev.data.ptr = p.get();
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev);
    pending_.push_back(std::move(p));
  }
}

bool ConnectionGate::on_readable(Pending& p) {
  if (p.fd < 0) return true;
  auto reject = [&](int status, const char* reason, const std::string& message) {
    {
      std::lock_guard lock(mutex_);
      ++counters_.rejected;
    }
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, p.fd, nullptr);
    reply_and_close(p.fd, status, reason, message);
    p.fd = -1;
    drop(p);
    return true;
  };
  const std::size_t cap = limits_.max_header_bytes + limits_.max_body_bytes + 1;
  char buf[16384];
  bool eof = false;  // a client that half-closes after its request is still answered
  while (p.buf.size() < cap) {
    const std::size_t want = std::min(sizeof buf, cap - p.buf.size());
    const ssize_t n = ::recv(p.fd, buf, want, 0);
    if (n > 0) {
      p.buf.append(buf, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      drop(p);  // reset
      return true;
    }
    eof = true;
    break;
  }
  auto incomplete = [&] {
    if (!eof) return false;
    drop(p);  // closed before the request was complete
    return true;
  };
  if (p.head_end == 0) {
    std::size_t end = p.buf.find("\r\n\r\n");
    std::size_t term = 4;
    const std::size_t lf = p.buf.find("\n\n");
    if (lf != std::string::npos && (end == std::string::npos || lf < end)) end = lf, term = 2;
    if (end == std::string::npos) {
      if (p.buf.size() > limits_.max_header_bytes) {
        return reject(431, "Request Header Fields Too Large",
                      "the request head is limited to " + std::to_string(limits_.max_header_bytes) +
                          " bytes");
      }
      return incomplete();
    }
    p.head_end = end + term;
    if (p.head_end > limits_.max_header_bytes) {
      return reject(
          431, "Request Header Fields Too Large",
          "the request head is limited to " + std::to_string(limits_.max_header_bytes) + " bytes");
    }
    const std::string head = lower(p.buf.substr(0, end + 1));
    const auto lines = static_cast<std::size_t>(std::count(head.begin(), head.end(), '\n'));
    if (lines > limits_.max_headers + 1) {
      return reject(431, "Request Header Fields Too Large",
                    "at most " + std::to_string(limits_.max_headers) + " header lines");
    }
    std::string v;
    if (header_value(head, "transfer-encoding:", &v)) {
      return reject(411, "Length Required", "a request body needs Content-Length");
    }
    if (header_value(head, "content-length:", &v)) {
      if (v.empty() || v.size() > 12 ||
          !std::all_of(v.begin(), v.end(), [](char ch) { return ch >= '0' && ch <= '9'; })) {
        return reject(400, "Bad Request", "invalid Content-Length");
      }
      p.body = static_cast<std::size_t>(std::stoull(v));
      if (p.body > limits_.max_body_bytes) {
        return reject(413, "Payload Too Large", "request body too large");
      }
    }
    p.expect_continue = header_value(head, "expect:", &v) && v == "100-continue";
  }
  if (p.buf.size() < p.head_end + p.body) {
    if (p.expect_continue) {
      static const char kContinue[] = "HTTP/1.1 100 Continue\r\n\r\n";
      ::send(p.fd, kContinue, sizeof kContinue - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
      p.expect_continue = false;
    }
    return incomplete();
  }
  // Complete: to a worker. Bytes after the request (pipelining) are not served.
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, p.fd, nullptr);
  auto c = std::make_unique<Connection>();
  c->fd = p.fd;
  c->peer = p.peer;
  c->peer_port = p.peer_port;
  p.buf.resize(p.head_end + p.body);
  c->request = std::move(p.buf);
  c->accepted = p.accepted;
  p.fd = -1;
  p.released = true;
  {
    std::lock_guard lock(mutex_);
    c->gate = this;  // from here the connection releases its own slot
    admitted_.push_back(std::move(c));
  }
  admitted_cv_.notify_one();
  return true;
}

void ConnectionGate::run_worker() {
  for (;;) {
    std::unique_ptr<Connection> c;
    {
      std::unique_lock lock(mutex_);
      admitted_cv_.wait(lock, [this] { return stopping_ || !admitted_.empty(); });
      if (stopping_) return;
      c = std::move(admitted_.front());
      admitted_.pop_front();
    }
    try {
      serve_(*c);
    } catch (const std::exception& e) {
      log::get("monitor")->error("serving {}: {}", c->peer, e.what());
    }
  }
}

}  // namespace toonstage::host
