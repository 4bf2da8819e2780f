#include "firmware-host/daemon/monitor_server.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <mutex>
#include <set>

#include "core/common/log.hpp"
#include "core/common/thread_priority.hpp"
#include "core/stage/frames.hpp"
#include "firmware-host/daemon/auth.hpp"
#include "firmware-host/daemon/connection_gate.hpp"

// Last: it pulls in <resolv.h>, whose `_res` macro breaks Eigen headers included after it.
#include <httplib.h>

namespace toonstage::host {

namespace {
constexpr const char* kBoundary = "toonframe";
using namespace std::chrono_literals;

void json_reply(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void error_reply(httplib::Response& res, int status, const std::string& message) {
  json_reply(res, status, nlohmann::json{{"error", message}});
}

int http_status(const Status& s) {
  switch (s.code()) {
    case Status::Code::kInvalidArgument: return 400;
    case Status::Code::kNotFound: return 404;
    case Status::Code::kBusy: return 409;
    case Status::Code::kPermission: return 403;
    case Status::Code::kUnsupported: return 501;
    default: return 500;
  }
}
// A Host header value as a name to compare: lower case, without the port and a trailing dot;
// "[::1]:8080" -> "::1".
std::string host_key(std::string h) {
  for (char& c : h) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (!h.empty() && h.front() == '[') {
    const std::size_t e = h.find(']');
    h = e == std::string::npos ? h.substr(1) : h.substr(1, e - 1);
  } else if (std::count(h.begin(), h.end(), ':') == 1) {
    h.erase(h.find(':'));
  }
  while (!h.empty() && h.back() == '.') h.pop_back();
  return h;
}

bool is_wildcard(const std::string& bind) {
  return bind.empty() || bind == "0.0.0.0" || bind == "::" || bind == "[::]";
}

// The names a request may carry in Host. A browser sends the name it resolved; a page of
// another origin that rebinds its own name to this address sends that name, so only names
// (and addresses) of this monitor are served.
std::set<std::string> allowed_host_names(const MonitorOptions& o) {
  std::set<std::string> names{"localhost", "127.0.0.1", "::1"};
  if (!is_wildcard(o.bind)) names.insert(host_key(o.bind));
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) == 0 && host[0] != 0) {
    const std::string h = host_key(host);
    names.insert(h);
    names.insert(h.substr(0, h.find('.')));
  }
  if (is_wildcard(o.bind)) {
    ifaddrs* ifs = nullptr;
    if (::getifaddrs(&ifs) == 0) {
      for (ifaddrs* i = ifs; i; i = i->ifa_next) {
        if (!i->ifa_addr) continue;
        char buf[INET6_ADDRSTRLEN] = {};
        if (i->ifa_addr->sa_family == AF_INET) {
          ::inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(i->ifa_addr)->sin_addr, buf,
                      sizeof buf);
        } else if (i->ifa_addr->sa_family == AF_INET6) {
          ::inet_ntop(AF_INET6, &reinterpret_cast<const sockaddr_in6*>(i->ifa_addr)->sin6_addr, buf,
                      sizeof buf);
        }
        if (buf[0]) names.insert(host_key(std::string("[") + buf + "]"));
      }
      ::freeifaddrs(ifs);
    }
  }
  for (const auto& n : o.allowed_hosts) {
    std::string k = host_key(n);
    if (k.find(':') != std::string::npos && n.front() != '[') k = host_key("[" + n + "]");
    if (!k.empty()) names.insert(k);
  }
  return names;
}

// httplib::Server's request parser, routing and response writer, fed by the gate: the whole
// request is already in memory, so reading never waits for the client. One request per
// connection.
class GatedHttpServer : public httplib::Server {
 public:
  void serve(httplib::Stream& strm) {
    bool closed = true;
    process_request(strm, true, closed, nullptr);
  }
  // cpp-httplib ends chunked streams once its listening socket is invalid (its shutdown test).
  void set_serving(bool on, int fd) { svr_sock_ = on ? fd : INVALID_SOCKET; }
};

// The admitted connection as cpp-httplib's Stream. A plain response must be written by the
// request's deadline; a stream (SSE, MJPEG) only within the write timeout per write.
class GateStream final : public httplib::Stream {
 public:
  GateStream(ConnectionGate::Connection& c, std::chrono::steady_clock::time_point deadline)
      : c_(c), deadline_(deadline) {}
  bool is_readable() const override { return pos_ < c_.request.size(); }
  bool is_writable() const override { return wait_writable(); }
  ssize_t read(char* ptr, size_t size) override {
    const std::size_t n = std::min(size, c_.request.size() - pos_);
    std::memcpy(ptr, c_.request.data() + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    for (;;) {
      const ssize_t n = ::send(c_.fd, ptr, size, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n >= 0) return n;
      if (errno == EINTR) continue;
      if ((errno != EAGAIN && errno != EWOULDBLOCK) || !wait_writable()) return -1;
    }
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.peer;
    port = c_.peer_port;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip.clear();
    port = 0;
  }
  socket_t socket() const override { return c_.fd; }
  void set_streaming() { streaming_ = true; }

 private:
  bool wait_writable() const {
    using namespace std::chrono;
    milliseconds wait = kWriteTimeout;
    if (!streaming_) {
      wait = std::min(wait, duration_cast<milliseconds>(deadline_ - steady_clock::now()));
      if (wait.count() <= 0) return false;
    }
    pollfd p{c_.fd, POLLOUT, 0};
    return ::poll(&p, 1, static_cast<int>(wait.count())) == 1 && (p.revents & POLLOUT) &&
           !(p.revents & (POLLERR | POLLHUP));
  }
  static constexpr std::chrono::milliseconds kWriteTimeout{5000};
  ConnectionGate::Connection& c_;
  std::chrono::steady_clock::time_point deadline_;
  std::size_t pos_ = 0;
  bool streaming_ = false;
};

// The stream of the request this worker serves (its handlers mark a stream as one).
thread_local GateStream* t_stream = nullptr;
void mark_streaming() {
  if (t_stream) t_stream->set_streaming();
}

#if defined(__SANITIZE_THREAD__)
// ThreadSanitizer builds only. The compiled part of cpp-httplib (not instrumented) builds
// function-local statics (Server::parse_request_line's regexes, the chunked writer's end
// marker) on the first request that needs them, in whichever worker serves it; the other workers
// then read them through the inline guard-byte check, an acquire TSan cannot see, and report a race
// with the first worker's construction. Serving one request of each kind on a throwaway server
// first builds them on a thread that is joined before our server's gate (and so its workers)
// exists: the construction then happens-before every use.
void warm_up_httplib_statics() {
  static std::once_flag once;
  std::call_once(once, [] {
    httplib::Server warm;
    warm.Get("/", [](const httplib::Request&, httplib::Response& res) { res.status = 204; });
    // The chunked writer's end marker is a function-local static string too (built by the first
    // stream that ends, read by every later one).
    warm.Get("/chunked", [](const httplib::Request&, httplib::Response& res) {
      res.set_chunked_content_provider("text/plain", [](std::size_t, httplib::DataSink& sink) {
        sink.write("x", 1);
        sink.done();
        return true;
      });
    });
    const int port = warm.bind_to_any_port("127.0.0.1");
    if (port <= 0) return;
    std::thread t([&warm] { warm.listen_after_bind(); });
    for (int i = 0; i < 200 && !warm.is_running(); ++i) std::this_thread::sleep_for(5ms);
    httplib::Client c("127.0.0.1", port);
    c.Get("/");
    c.Get("/chunked");
    warm.stop();
    t.join();
  });
}
#endif
}  // namespace

struct MonitorServer::Impl {
  Impl(const MonitorOptions& o)
      : mjpeg(o.max_clients, o.client_buffer),
        sse(o.max_clients, o.client_buffer),
        allowed_hosts(allowed_host_names(o)) {}
  GatedHttpServer server;
  std::unique_ptr<ConnectionGate> gate;
  Broadcaster mjpeg;
  Broadcaster sse;
  std::atomic<std::size_t> streaming{0};
  std::atomic<std::uint64_t> requests{0}, unauthorized{0}, bad_requests{0}, rejected{0},
      wrong_host{0};
  std::set<std::string> allowed_hosts;
  std::atomic<bool> stopping{false};
  LatencyStats event_write{4096}, toon_write{1024};
  // The handlers of the methods cpp-httplib 0.11 reads a request body for, by "METHOD /path":
  // the pre-routing handler dispatches a request without Content-Length or Transfer-Encoding
  // here itself (see start()).
  std::map<std::string, httplib::Server::Handler> body_routes;
};

MonitorServer::MonitorServer(MonitorOptions options, MonitorHandlers handlers)
    : options_(std::move(options)),
      handlers_(std::move(handlers)),
      impl_(std::make_unique<Impl>(options_)) {}

MonitorServer::~MonitorServer() {
  stop();
}

Status MonitorServer::start() {
  auto logger = log::get("monitor");
  auto& svr = impl_->server;
  Impl* impl = impl_.get();
  const MonitorOptions& opt = options_;
  MonitorHandlers& h = handlers_;

  // The gate (connection_gate.hpp) accepts, bounds and reads every request (TCP_NODELAY on
  // each: Nagle + delayed ACK otherwise stall every small response by ~40 ms, NOTES.md).
  svr.set_payload_max_length(opt.max_request_bytes);
  // No other origin may frame the page: its controls would be clickjacked.
  svr.set_default_headers({{"X-Content-Type-Options", "nosniff"},
                           {"Cache-Control", "no-store"},
                           {"X-Frame-Options", "DENY"},
                           {"Content-Security-Policy", "frame-ancestors 'none'"}});
  // A request without Content-Length or Transfer-Encoding has no body (RFC 9112 6.3), but
  // cpp-httplib 0.11 reads a POST/PUT/PATCH/DELETE body "until the connection closes" then: a
  // plain `curl -X POST .../api/takes/stop` waited out the 5 s read timeout and got 400, so the
  // take never stopped (the soak's leftover recorder thread and file). Such requests are
  // dispatched here, with their empty body, before httplib tries to read one.
  svr.set_pre_routing_handler([impl](const httplib::Request& req, httplib::Response& res) {
    impl->requests.fetch_add(1, std::memory_order_relaxed);
    // DNS rebinding: a page of another origin whose name now resolves here sends its own name.
    // (No Host at all is no browser's request, so no page's.)
    if (req.has_header("Host") &&
        !impl->allowed_hosts.count(host_key(req.get_header_value("Host")))) {
      impl->wrong_host.fetch_add(1, std::memory_order_relaxed);
      error_reply(res, 421,
                  "Host '" + req.get_header_value("Host") +
                      "' is not a name of this monitor (add it to monitor.allowed_hosts)");
      return httplib::Server::HandlerResponse::Handled;
    }
    const bool body_method = req.method == "POST" || req.method == "PUT" || req.method == "PATCH" ||
                             req.method == "DELETE" || req.method == "PRI";
    if (!body_method || req.has_header("Content-Length") || req.has_header("Transfer-Encoding"))
      return httplib::Server::HandlerResponse::Unhandled;
    const auto it = impl->body_routes.find(req.method + " " + req.path);
    if (it == impl->body_routes.end()) {
      res.status = 404;  // the error handler writes the body
    } else {
      it->second(req, res);
    }
    return httplib::Server::HandlerResponse::Handled;
  });
  svr.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) {
      const std::string msg = res.status == 404   ? "no such endpoint"
                              : res.status == 413 ? "request body too large"
                              : res.status == 405 ? "method not allowed"
                                                  : "HTTP " + std::to_string(res.status);
      res.set_content(nlohmann::json{{"error", msg}}.dump(), "application/json");
    }
  });
  svr.set_exception_handler(
      [logger](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
        std::string what = "internal error";
        try {
          if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          what = e.what();
        } catch (...) {
        }
        logger->error("{} {}: {}", req.method, req.path, what);
        error_reply(res, 500, "internal error");
      });

  auto authorized = [impl, &opt](const httplib::Request& req, httplib::Response& res) {
    if (bearer_matches(req.get_header_value("Authorization"), opt.token)) return true;
    impl->unauthorized.fetch_add(1, std::memory_order_relaxed);
    res.set_header("WWW-Authenticate", "Bearer realm=\"toonstaged\"");
    error_reply(res, 401,
                "this request needs 'Authorization: Bearer TOKEN' (see monitor.token_file)");
    return false;
  };
  // Parses a JSON object body; answers 415/400 itself on failure.
  auto json_body = [impl](const httplib::Request& req, httplib::Response& res, nlohmann::json* out,
                          bool allow_empty) {
    if (req.body.empty() && allow_empty) {
      *out = nlohmann::json::object();
      return true;
    }
    const std::string ct = req.get_header_value("Content-Type");
    if (ct.rfind("application/json", 0) != 0) {
      impl->bad_requests.fetch_add(1, std::memory_order_relaxed);
      error_reply(res, 415, "Content-Type must be application/json");
      return false;
    }
    try {
      *out = nlohmann::json::parse(req.body);
    } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for 1e999
      impl->bad_requests.fetch_add(1, std::memory_order_relaxed);
      error_reply(res, 400, std::string("invalid JSON: ") + e.what());
      return false;
    }
    if (!out->is_object()) {
      impl->bad_requests.fetch_add(1, std::memory_order_relaxed);
      error_reply(res, 400, "the body must be a JSON object");
      return false;
    }
    return true;
  };
  auto reserve_client = [impl, &opt]() {
    std::size_t n = impl->streaming.load();
    while (n < opt.max_clients) {
      if (impl->streaming.compare_exchange_weak(n, n + 1)) return true;
    }
    impl->rejected.fetch_add(1, std::memory_order_relaxed);
    return false;
  };

  // Routes with a request body, also reachable without one (the pre-routing handler above).
  auto put = [&svr, impl](const std::string& path, httplib::Server::Handler handler) {
    impl->body_routes["PUT " + path] = handler;
    svr.Put(path, std::move(handler));
  };
  auto post = [&svr, impl](const std::string& path, httplib::Server::Handler handler) {
    impl->body_routes["POST " + path] = handler;
    svr.Post(path, std::move(handler));
  };
  auto del = [&svr, impl](const std::string& path, httplib::Server::Handler handler) {
    impl->body_routes["DELETE " + path] = handler;
    svr.Delete(path, std::move(handler));
  };

  svr.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(monitor_page_html(), "text/html; charset=utf-8");
  });

  svr.Get("/stream.mjpeg", [impl, reserve_client](const httplib::Request&, httplib::Response& res) {
    if (!reserve_client()) return error_reply(res, 503, "too many streaming clients");
    std::shared_ptr<Broadcaster::Subscription> sub = impl->mjpeg.subscribe(true);
    if (!sub) {
      impl->streaming.fetch_sub(1);
      return error_reply(res, 503, "too many streaming clients");
    }
    mark_streaming();
    // A viewer that leaves is only noticed when a write to its socket fails. While no frame is
    // published (a stalled camera or renderer) nothing was written, so a viewer that left then
    // kept its worker, its socket and its streaming slot until the next frame, or for good.
    // After a second without a frame the last part is sent again (a repeat of the picture on
    // screen; before the first part, a CRLF of multipart preamble, which readers ignore).
    struct MjpegState {
      Message last;
      int idle = 0;
    };
    auto state = std::make_shared<MjpegState>();
    res.set_chunked_content_provider(
        std::string("multipart/x-mixed-replace; boundary=") + kBoundary,
        [impl, sub, state](std::size_t, httplib::DataSink& sink) {
          auto m = sub->queue().pop(250ms);
          if (!m) {
            if (sub->queue().closed() || impl->stopping) {
              sink.done();
              return true;
            }
            if (++state->idle < 4) return true;
            state->idle = 0;
            if (!state->last) return sink.write("\r\n", 2);
            return sink.write(state->last->bytes.data(), state->last->bytes.size());
          }
          state->idle = 0;
          state->last = *m;
          if (!sink.write((*m)->bytes.data(), (*m)->bytes.size())) return false;
          if ((*m)->origin_ns > 0)
            impl->toon_write.add(stage::monotonic_now_ns() - (*m)->origin_ns);
          return true;
        },
        [impl](bool) { impl->streaming.fetch_sub(1); });
  });

  svr.Get("/events",
          [impl, reserve_client, &h, &opt](const httplib::Request& req, httplib::Response& res) {
            if (!reserve_client()) return error_reply(res, 503, "too many streaming clients");
            std::shared_ptr<Broadcaster::Subscription> sub = impl->sse.subscribe(false);
            if (!sub) {
              impl->streaming.fetch_sub(1);
              return error_reply(res, 503, "too many streaming clients");
            }
            mark_streaming();
            // Only a client with the bearer token gets a real-time writer: SCHED_FIFO threads
            // preempt the pose path's own, so a stranger must not be able to make max_clients of
            // them. (A browser's EventSource sends no Authorization header: the page's stream is
            // served by a normal thread; consumers that need the pose path's latency present the
            // token.)
            const bool realtime = bearer_matches(req.get_header_value("Authorization"), opt.token);
            auto first = std::make_shared<std::string>("retry: 1000\n\n");
            if (h.skeleton_json) {
              const std::string sk = h.skeleton_json();
              if (!sk.empty()) *first += "event: skeleton\ndata: " + sk + "\n\n";
            }
            auto idle = std::make_shared<int>(0);
            res.set_chunked_content_provider(
                "text/event-stream",
                [impl, sub, first, idle, realtime](std::size_t, httplib::DataSink& sink) {
                  if (!first->empty()) {
                    // Each pose wakes this worker: while it streams an authenticated client's
                    // events, it is latency-critical (thread_priority.hpp); the releaser below
                    // gives the pool thread back as it was.
                    if (realtime) make_thread_latency_critical(latency_critical_priority());
                    const bool ok = sink.write(first->data(), first->size());
                    first->clear();
                    if (!ok) return false;
                  }
                  auto m = sub->queue().pop(250ms);
                  if (!m) {
                    if (sub->queue().closed() || impl->stopping) {
                      sink.done();
                      return true;
                    }
                    // A comment every second finds clients that went away without a FIN.
                    if (++*idle >= 4) {
                      *idle = 0;
                      static const char ping[] = ": ping\n\n";
                      return sink.write(ping, sizeof ping - 1);
                    }
                    return true;
                  }
                  *idle = 0;
                  if (!sink.write((*m)->bytes.data(), (*m)->bytes.size())) return false;
                  if ((*m)->origin_ns > 0)
                    impl->event_write.add(stage::monotonic_now_ns() - (*m)->origin_ns);
                  return true;
                },
                [impl, realtime](bool) {
                  if (realtime) make_thread_normal();
                  impl->streaming.fetch_sub(1);
                });
          });

  svr.Get("/api/status", [&h](const httplib::Request&, httplib::Response& res) {
    if (!h.status) return error_reply(res, 503, "status unavailable");
    json_reply(res, 200, h.status());
  });
  // The pose stream's skeleton: {"names": [...], "parents": [...]} in the order of the SSE
  // pose message's joints and rotations.
  svr.Get("/api/skeleton", [&h](const httplib::Request&, httplib::Response& res) {
    const std::string sk = h.skeleton_json ? h.skeleton_json() : std::string();
    if (sk.empty()) return error_reply(res, 503, "skeleton unavailable");
    res.set_content(sk, "application/json");
  });
  svr.Get("/api/clock", [](const httplib::Request&, httplib::Response& res) {
    json_reply(res, 200, nlohmann::json{{"monotonic_ns", stage::monotonic_now_ns()}});
  });
  svr.Get("/metrics", [&h](const httplib::Request&, httplib::Response& res) {
    if (!h.metrics) return error_reply(res, 503, "metrics unavailable");
    res.set_content(h.metrics(), "text/plain; version=0.0.4; charset=utf-8");
  });
  svr.Get("/api/params", [&h](const httplib::Request&, httplib::Response& res) {
    if (!h.params) return error_reply(res, 503, "parameters unavailable");
    json_reply(res, 200, h.params());
  });
  put("/api/params",
      [&h, authorized, json_body, impl](const httplib::Request& req, httplib::Response& res) {
        if (!authorized(req, res)) return;
        nlohmann::json patch;
        if (!json_body(req, res, &patch, false)) return;
        if (!h.set_params) return error_reply(res, 503, "parameters unavailable");
        std::string err;
        if (!h.set_params(patch, &err)) {
          impl->bad_requests.fetch_add(1, std::memory_order_relaxed);
          return error_reply(res, 422, err);
        }
        json_reply(res, 200, h.params ? h.params() : nlohmann::json::object());
      });
  svr.Get("/api/takes", [&h](const httplib::Request&, httplib::Response& res) {
    if (!h.takes) return error_reply(res, 503, "recorder unavailable");
    json_reply(res, 200, h.takes());
  });
  post("/api/takes",
       [&h, authorized, json_body](const httplib::Request& req, httplib::Response& res) {
         if (!authorized(req, res)) return;
         nlohmann::json body;
         if (!json_body(req, res, &body, true)) return;
         std::string name;
         for (const auto& [k, v] : body.items()) {
           if (k != "name") return error_reply(res, 422, "unknown field '" + k + "' (only 'name')");
           if (!v.is_string()) return error_reply(res, 422, "'name' must be a string");
           name = v.get<std::string>();
         }
         if (!name.empty() && !is_safe_take_name(name)) {
           return error_reply(
               res, 422, "take names are 1-64 characters of [A-Za-z0-9._-], not starting with '.'");
         }
         if (!h.start_take) return error_reply(res, 503, "recorder unavailable");
         nlohmann::json out;
         const Status s = h.start_take(name, &out);
         if (!s) return error_reply(res, http_status(s), s.message());
         json_reply(res, 201, out);
       });
  post("/api/takes/stop", [&h, authorized](const httplib::Request& req, httplib::Response& res) {
    if (!authorized(req, res)) return;
    if (!h.stop_take) return error_reply(res, 503, "recorder unavailable");
    nlohmann::json out;
    const Status s = h.stop_take(&out);
    if (!s) return error_reply(res, http_status(s), s.message());
    json_reply(res, 200, out);
  });

  // Joint edits (paper §5): the operator drags a joint's target in the skeleton view.
  svr.Get("/api/edits", [&h](const httplib::Request&, httplib::Response& res) {
    if (!h.edits) return error_reply(res, 503, "edits unavailable");
    json_reply(res, 200, h.edits());
  });
  svr.Get("/api/edits.yaml", [&h](const httplib::Request&, httplib::Response& res) {
    if (!h.edits_yaml) return error_reply(res, 503, "edits unavailable");
    res.set_header("Content-Disposition", "attachment; filename=\"edits.yaml\"");
    res.set_content(h.edits_yaml(), "application/yaml; charset=utf-8");
  });
  post("/api/edits",
       [&h, authorized, json_body, impl](const httplib::Request& req, httplib::Response& res) {
         if (!authorized(req, res)) return;
         nlohmann::json body;
         if (!json_body(req, res, &body, false)) return;
         if (!h.add_edit) return error_reply(res, 503, "edits unavailable");
         nlohmann::json out;
         const Status s = h.add_edit(body, &out);
         if (!s) {
           impl->bad_requests.fetch_add(1, std::memory_order_relaxed);
           return error_reply(res, 422, s.message());
         }
         json_reply(res, 201, out);
       });
  del("/api/edits", [&h, authorized](const httplib::Request& req, httplib::Response& res) {
    if (!authorized(req, res)) return;
    if (!h.clear_edits) return error_reply(res, 503, "edits unavailable");
    h.clear_edits();
    json_reply(res, 200, h.edits ? h.edits() : nlohmann::json::object());
  });

  GateLimits limits;
  limits.max_connections = opt.max_connections;
  limits.max_connections_per_client = opt.max_connections_per_client;
  limits.max_header_bytes = opt.max_header_bytes;
  limits.max_headers = opt.max_headers;
  limits.max_body_bytes = opt.max_request_bytes;
  limits.request_timeout = opt.request_timeout;
  // Streams hold a worker each (at most max_clients); plain requests are served from memory in
  // microseconds, so a few more workers serve them.
  const std::size_t workers = opt.max_clients + 4;
  const auto timeout = opt.request_timeout;
  impl->gate = std::make_unique<ConnectionGate>(
      limits, workers, [impl, timeout](ConnectionGate::Connection& c) {
        GateStream strm(c, std::chrono::steady_clock::now() + timeout);
        t_stream = &strm;
        impl->server.serve(strm);
        t_stream = nullptr;
      });
  if (Status s = impl->gate->bind(opt.bind, opt.port); !s) return s;
  port_ = impl->gate->port();
  if (!is_loopback_address(opt.bind)) {
    logger->warn(
        "monitor bound to {}:{}, wider than loopback: anyone on that network can watch; "
        "changes still need the bearer token",
        opt.bind, port_);
  }
#if defined(__SANITIZE_THREAD__)
  warm_up_httplib_statics();
#endif
  svr.set_serving(true, impl->gate->listen_fd());
  impl->gate->start();
  started_ = true;
  logger->info("monitor on http://{}:{}/", opt.bind, port_);
  return Status::ok();
}

void MonitorServer::stop() {
  if (!started_) return;
  started_ = false;
  impl_->stopping = true;
  impl_->mjpeg.close_all();
  impl_->sse.close_all();
  impl_->server.set_serving(false, -1);
  impl_->gate->stop();
}

void MonitorServer::publish_jpeg(const std::string& jpeg, std::int64_t due_ns) {
  auto part = std::make_shared<OutMessage>();
  part->origin_ns = due_ns;
  std::string& b = part->bytes;
  b.reserve(jpeg.size() + 128);
  b.append("--").append(kBoundary).append("\r\nContent-Type: image/jpeg\r\nContent-Length: ");
  b.append(std::to_string(jpeg.size())).append("\r\n\r\n").append(jpeg).append("\r\n");
  impl_->mjpeg.publish(std::move(part));
}

void MonitorServer::publish_event(const char* event, const std::string& json,
                                  std::int64_t origin_ns) {
  auto msg = std::make_shared<OutMessage>();
  msg->origin_ns = origin_ns;
  msg->bytes.reserve(json.size() + 32);
  msg->bytes.append("event: ").append(event).append("\ndata: ").append(json).append("\n\n");
  impl_->sse.publish(std::move(msg));
}

LatencySummary MonitorServer::event_write_latency() const {
  return impl_->event_write.summary();
}

LatencySummary MonitorServer::toon_write_latency() const {
  return impl_->toon_write.summary();
}

MonitorCounters MonitorServer::counters() const {
  MonitorCounters c;
  c.mjpeg_clients = impl_->mjpeg.clients();
  c.sse_clients = impl_->sse.clients();
  c.mjpeg_frames = impl_->mjpeg.published();
  c.sse_events = impl_->sse.published();
  c.client_drops = impl_->mjpeg.client_drops() + impl_->sse.client_drops();
  c.rejected_clients = impl_->rejected.load();
  c.requests = impl_->requests.load();
  c.unauthorized = impl_->unauthorized.load();
  c.bad_requests = impl_->bad_requests.load();
  c.wrong_host = impl_->wrong_host.load();
  if (impl_->gate) {
    const GateCounters g = impl_->gate->counters();
    c.open_connections = g.open_connections;
    c.refused_connections = g.refused;
    c.evicted_connections = g.evicted;
    c.timed_out_requests = g.timed_out;
    c.rejected_requests = g.rejected;
  }
  return c;
}

}  // namespace toonstage::host
