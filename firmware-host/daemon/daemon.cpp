#include "firmware-host/daemon/daemon.hpp"

#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>

#include "core/common/log.hpp"
#include "core/common/version.hpp"
#include "firmware-host/daemon/auth.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/monitor_server.hpp"
#include "firmware-host/daemon/notify.hpp"
#include "firmware-host/daemon/osc_sender.hpp"
#include "firmware-host/daemon/pipeline.hpp"
#include "firmware-host/daemon/recorder.hpp"
#include "firmware-host/daemon/vmc_sender.hpp"

namespace toonstage::host {

std::filesystem::path resolve_state_directory(const std::optional<std::string>& option,
                                              const std::string& configured) {
  if (option && !option->empty()) return *option;
  if (!configured.empty()) return configured;
  if (const char* s = std::getenv("STATE_DIRECTORY"); s && *s) {
    // systemd may pass several, colon-separated: the first is ours.
    std::string v(s);
    return v.substr(0, v.find(':'));
  }
  return "/var/lib/toonstage";
}

namespace {

Status write_file_atomically(const std::filesystem::path& p, const std::string& bytes) {
  const auto tmp = p.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out.flush()) return {Status::Code::kIo, "cannot write " + tmp};
  }
  std::error_code ec;
  std::filesystem::rename(tmp, p, ec);
  if (ec) return {Status::Code::kIo, "cannot rename " + tmp + ": " + ec.message()};
  return Status::ok();
}

// The marker source's "waiting" words (StageDevices::status) while its hub is not connected:
// absent since the start or unplugged; empty while it streams.
std::string marker_waiting(const nlohmann::json& status) {
  if (!status.contains("devices")) return {};
  for (const auto& d : status["devices"])
    if (d.value("kind", "") == "markers" && d.contains("waiting")) return d["waiting"];
  return {};
}

}  // namespace

int run_daemon(const DaemonOptions& options) {
  using namespace std::chrono;
  log::init_stderr(options.journal_log);
  auto logger = log::get("daemon");

  DaemonConfig config;
  try {
    config = options.config ? load_config(*options.config) : default_config();
  } catch (const ConfigError& e) {
    logger->error("{}", e.what());
    return 2;
  }
  if (options.check_only) {
    logger->info("{}: configuration is valid", config.file.string());
    return 0;
  }
  if (options.bind) config.monitor.bind = *options.bind;
  if (options.port) config.monitor.port = *options.port;
  std::string err;
  const std::string levels = options.log_levels.value_or(config.log_level);
  if (!log::set_levels(levels, &err)) {
    logger->error("log level '{}': {}", levels, err);
    return 2;
  }

  if (::geteuid() == 0 && !options.allow_root) {
    logger->error(
        "refusing to run as root: run as the toonstage user (systemd/toonstaged.service "
        "does), or pass --allow-root if you really mean it");
    return 1;
  }
  if (::geteuid() == 0) logger->warn("running as root (--allow-root)");

  // Every thread started from here on inherits the blocked mask; only this thread takes them.
  sigset_t signals;
  sigemptyset(&signals);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&signals, s);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  ::signal(SIGPIPE, SIG_IGN);  // a vanished client is a failed write, not a dead daemon

  const auto state = resolve_state_directory(options.state_directory, config.state_directory);
  std::error_code ec;
  std::filesystem::create_directories(state, ec);
  if (ec) {
    logger->error("state directory {}: {}", state.string(), ec.message());
    return 1;
  }
  const auto token_file = config.monitor.token_file.empty()
                              ? state / "token"
                              : config.resolve(config.monitor.token_file);
  std::string token;
  if (config.monitor.enabled) {
    if (Status s = load_token(token_file, true, &token); !s) {
      logger->error("{}", s.message());
      return 1;
    }
    logger->info("control token in {} (send it as 'Authorization: Bearer ...')",
                 token_file.string());
  }

  ParamsStore params(config.params);
  RecorderOptions ro;
  ro.directory = config.recorder.directory.empty() ? state / "takes"
                                                   : config.resolve(config.recorder.directory);
  ro.finalise.video = config.recorder.video;
  ro.finalise.markers = config.recorder.markers;
  ro.flush_interval_ms = config.recorder.flush_interval_ms;
  ro.max_seconds = config.recorder.max_seconds;
  Recorder recorder(ro);

  Pipeline pipeline(config, &params);
  OscSender osc;
  VmcSender vmc;
  pipeline.set_osc(&osc);
  pipeline.set_vmc(&vmc);
  pipeline.set_recorder(&recorder);

  const Status started = pipeline.start();
  if (!started) {
    logger->error("pipeline: {}", started.message());
    return 1;
  }
  if (config.osc.enabled) {
    if (Status s =
            osc.open(config.osc.host, config.osc.port, config.osc.prefix, pipeline.joint_names());
        !s) {
      logger->error("{}", s.message());
      pipeline.stop();
      return 1;
    }
    log::get("osc")->info("poses to osc.udp://{}:{}{}", config.osc.host, config.osc.port,
                          config.osc.prefix);
  }
  if (config.vmc.enabled) {
    const auto& pj = pipeline.pose_joints();
    if (Status s = vmc.open(config.vmc.host, config.vmc.port, pj.names, pj.parents); !s) {
      logger->error("vmc: {}", s.message());
      pipeline.stop();
      return 1;
    }
    log::get("vmc")->info("cartoon pose to VMC receivers at udp://{}:{} ({} humanoid bones)",
                          config.vmc.host, config.vmc.port, vmc.mapped_bones());
  }

  const auto t_start = steady_clock::now();
  std::unique_ptr<MonitorServer> monitor;
  if (config.monitor.enabled) {
    MonitorOptions mo;
    mo.bind = config.monitor.bind;
    mo.port = config.monitor.port;
    mo.token = token;
    mo.stage_name = config.stage_name;
    mo.max_clients = static_cast<std::size_t>(config.monitor.max_clients);
    mo.client_buffer = static_cast<std::size_t>(config.monitor.client_buffer_frames);
    mo.max_request_bytes = config.monitor.max_request_bytes;
    mo.allowed_hosts = config.monitor.allowed_hosts;
    MonitorHandlers h;
    h.status = [&, t_start]() {
      nlohmann::json j = pipeline.status();
      // No poses because the hub is not there: say so rather than "starting" / "waiting for
      // markers" (a hub absent since the start never leaves "starting" otherwise).
      if (const auto w = marker_waiting(j); !w.empty() && j.value("state", "") != "running")
        j["state"] = w;
      j["stage"] = config.stage_name;
      j["version"] = kVersion;
      j["uptime_s"] = duration<double>(steady_clock::now() - t_start).count();
      j["config"] = config.file.string();
      j["params_version"] = params.get().version;
      j["recorder"] = recorder.status();
      j["osc"] = {{"enabled", osc.is_open()}, {"sent", osc.sent()}, {"errors", osc.errors()}};
      j["vmc"] = {{"enabled", vmc.is_open()},
                  {"sent", vmc.sent()},
                  {"errors", vmc.errors()},
                  {"bones", vmc.mapped_bones()}};
      if (monitor) {
        const auto c = monitor->counters();
        j["monitor"] = {{"bind", monitor->bind_address()},
                        {"port", monitor->port()},
                        {"mjpeg_clients", c.mjpeg_clients},
                        {"sse_clients", c.sse_clients},
                        {"client_drops", c.client_drops},
                        {"rejected_clients", c.rejected_clients},
                        {"requests", c.requests},
                        {"unauthorized", c.unauthorized},
                        {"wrong_host", c.wrong_host},
                        {"open_connections", c.open_connections},
                        {"refused_connections", c.refused_connections},
                        {"evicted_connections", c.evicted_connections},
                        {"timed_out_requests", c.timed_out_requests},
                        {"rejected_requests", c.rejected_requests}};
        // The daemon's whole share of a pose's delay beyond L, up to the client's socket: from
        // the marker packet's receipt to the SSE write; and a toon frame's beyond its lookahead.
        j["monitor"]["pose_packet_to_socket"] = to_json(monitor->event_write_latency());
        j["monitor"]["toon_due_to_socket"] = to_json(monitor->toon_write_latency());
      }
      return j;
    };
    h.metrics = [&]() {
      std::string m = pipeline.metrics();
      if (monitor) {
        const auto c = monitor->counters();
        m += "# HELP toonstage_monitor_clients Streaming monitor clients.\n"
             "# TYPE toonstage_monitor_clients gauge\n";
        m +=
            "toonstage_monitor_clients{stream=\"mjpeg\"} " + std::to_string(c.mjpeg_clients) + "\n";
        m += "toonstage_monitor_clients{stream=\"sse\"} " + std::to_string(c.sse_clients) + "\n";
        m += "# HELP toonstage_monitor_client_drops_total Frames a slow client never got.\n"
             "# TYPE toonstage_monitor_client_drops_total counter\n";
        m += "toonstage_monitor_client_drops_total " + std::to_string(c.client_drops) + "\n";
        m += "# HELP toonstage_socket_latency_seconds Marker packet receipt to the pose event "
             "written to a client's socket; toon frame capture + lookahead to its last byte "
             "written.\n# TYPE toonstage_socket_latency_seconds summary\n";
        m += prometheus_summary("toonstage_socket_latency_seconds", "path=\"pose\"",
                                monitor->event_write_latency());
        m += prometheus_summary("toonstage_socket_latency_seconds", "path=\"toon\"",
                                monitor->toon_write_latency());
        m += "# HELP toonstage_http_unauthorized_total Requests refused for a bad token.\n"
             "# TYPE toonstage_http_unauthorized_total counter\n";
        m += "toonstage_http_unauthorized_total " + std::to_string(c.unauthorized) + "\n";
      }
      m += "# HELP toonstage_osc_bundles_total OSC bundles sent.\n"
           "# TYPE toonstage_osc_bundles_total counter\n";
      m += "toonstage_osc_bundles_total " + std::to_string(osc.sent()) + "\n";
      m += "# HELP toonstage_recording Whether a take is recording.\n"
           "# TYPE toonstage_recording gauge\n";
      m += std::string("toonstage_recording ") + (recorder.recording() ? "1" : "0") + "\n";
      return m;
    };
    h.params = [&]() { return live_params_document(params.get()); };
    h.set_params = [&](const nlohmann::json& patch, std::string* e) {
      if (!params.apply(patch, e)) return false;
      log::get("daemon")->info("parameters changed: {}", patch.dump());
      return true;
    };
    h.start_take = [&](const std::string& name, nlohmann::json* out) {
      return recorder.start(name, pipeline.take_setup(), out);
    };
    h.stop_take = [&](nlohmann::json* out) { return recorder.stop(out); };
    h.takes = [&]() { return recorder.list(); };
    h.skeleton_json = [&]() { return pipeline.skeleton_json(); };
    h.edits = [&]() { return pipeline.edits_json(); };
    h.add_edit = [&](const nlohmann::json& body, nlohmann::json* out) {
      return pipeline.add_edit(body, out);
    };
    h.clear_edits = [&]() { pipeline.clear_edits(); };
    h.edits_yaml = [&]() { return pipeline.edits_yaml(); };
    monitor = std::make_unique<MonitorServer>(mo, std::move(h));
    // The handlers reach the server through `monitor` (declared above, alive until the server
    // has stopped); it is set before start(), so no handler runs before it.
    if (Status s = monitor->start(); !s) {
      logger->error("monitor: {}", s.message());
      pipeline.stop();
      return 1;
    }
    pipeline.set_monitor(monitor.get());
    if (options.port_file) {
      (void)write_file_atomically(*options.port_file, std::to_string(monitor->port()) + "\n");
    }
  }

  if (config.recorder.autostart) {
    nlohmann::json info;
    if (Status s = recorder.start(config.recorder.take_name, pipeline.take_setup(), &info); !s)
      logger->error("recorder autostart: {}", s.message());
  }

  SystemdNotifier notifier;
  const std::string url =
      monitor ? "http://" + config.monitor.bind + ":" + std::to_string(monitor->port()) + "/"
              : std::string("(monitor disabled)");
  {
    const auto w = marker_waiting(pipeline.status());
    notifier.ready((w.empty() ? std::string("streaming") : w) + "; monitor " + url);
  }
  logger->info("toonstaged {} running stage '{}' ({}); monitor {}", kVersion, config.stage_name,
               config.file.string(), url);

  const auto watchdog_period = microseconds(notifier.watchdog_usec() / 2);
  const stage::Nanos stall = static_cast<stage::Nanos>(config.pipeline.watchdog_stall_s * 1e9);
  auto last_snapshot = steady_clock::now();
  auto last_status = steady_clock::now();
  auto last_watchdog = steady_clock::now();
  bool reported_wedged = false;
  int exit_code = 0;
  while (true) {
    timespec timeout{0, 100'000'000};
    siginfo_t info{};
    const int sig = sigtimedwait(&signals, &info, &timeout);
    if (sig == SIGTERM || sig == SIGINT) {
      logger->info("{}: stopping", sig == SIGTERM ? "SIGTERM" : "SIGINT");
      break;
    }
    if (sig == SIGHUP) {
      notifier.reloading();
      if (options.config) {
        try {
          DaemonConfig next = load_config(*options.config);
          // The command-line overrides hold for the re-read file as for the first.
          if (options.bind) next.monitor.bind = *options.bind;
          if (options.port) next.monitor.port = *options.port;
          params.replace(next.params);
          logger->info("SIGHUP: live parameters re-read from {}", options.config->string());
          const auto ignored = keys_needing_restart(config, next);
          if (!ignored.empty()) {
            std::string list;
            for (const auto& k : ignored) list += (list.empty() ? "" : ", ") + k;
            logger->warn("SIGHUP: changed but not applied, need a restart: {}", list);
          }
        } catch (const ConfigError& e) {
          logger->error("SIGHUP: {} (keeping the running parameters)", e.what());
        }
      } else {
        logger->info("SIGHUP: running the embedded configuration, nothing to re-read");
      }
      notifier.ready("streaming; monitor " + url);
    }
    const auto now = steady_clock::now();
    const stage::Nanos mono = stage::monotonic_now_ns();
    const bool flowing = pipeline.last_output_ns() > 0 && mono - pipeline.last_output_ns() < stall;
    // Fed while every stage thread turns its loop: a wedged thread gets the daemon restarted,
    // a stage without input (a hub unplugged, a playback that ended) does not.
    const std::string wedged = pipeline.stalled_thread(stall);
    if (notifier.watchdog_usec() > 0 && wedged.empty() && now - last_watchdog >= watchdog_period) {
      notifier.watchdog();
      last_watchdog = now;
    }
    if (!wedged.empty() && !reported_wedged) {
      logger->error("{} has not turned for {:.1f} s: the watchdog is no longer fed", wedged,
                    config.pipeline.watchdog_stall_s);
    }
    reported_wedged = !wedged.empty();
    recorder.poll();
    if (now - last_snapshot >= seconds(2)) {
      last_snapshot = now;
      if (auto jpeg = pipeline.latest_jpeg())
        (void)write_file_atomically(state / "latest-toon.jpg", *jpeg);
    }
    if (now - last_status >= seconds(5)) {
      last_status = now;
      const auto a = pipeline.stage_summary("added_latency");
      const std::string hub_waiting = flowing ? std::string() : marker_waiting(pipeline.status());
      notifier.status((!wedged.empty()        ? wedged + " wedged"
                       : flowing              ? "streaming"
                       : !hub_waiting.empty() ? hub_waiting
                                              : "waiting for markers") +
                      std::string("; ") + std::to_string(pipeline.poses_out()) +
                      " poses, added latency p99 " + std::to_string(a.p99_ms) + " ms, drops " +
                      std::to_string(pipeline.total_drops()));
    }
  }
  notifier.stopping();
  const auto t0 = steady_clock::now();
  pipeline.stop();
  const auto t1 = steady_clock::now();
  // A take is not finished here (a long one takes longer than TimeoutStopSec): its journal gets
  // its End record and is closed, and `toonstage recover` finishes it.
  const bool had_take = recorder.recording() || recorder.finishing();
  recorder.shutdown();
  if (had_take) {
    logger->warn(
        "a take was recording or finishing: its journal is closed; finish it with "
        "`toonstage recover {}`",
        recorder.directory().string());
  }
  const auto t2 = steady_clock::now();
  if (monitor) monitor->stop();
  const auto ms = [](auto a, auto b) { return duration<double, std::milli>(b - a).count(); };
  logger->info("stopped in {:.0f} ms (pipeline {:.0f}, take {:.0f}, monitor {:.0f})",
               ms(t0, steady_clock::now()), ms(t0, t1), ms(t1, t2), ms(t2, steady_clock::now()));
  return exit_code;
}

}  // namespace toonstage::host
