#include "firmware-host/daemon/recorder.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>

#include "core/common/log.hpp"
#include "core/common/version.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "firmware-host/daemon/auth.hpp"
#include "firmware-host/daemon/mjpeg_avi.hpp"

namespace toonstage::host {

namespace {

template <typename T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}

// Reads little-endian values from a payload, refusing to run past its end.
class Cursor {
 public:
  explicit Cursor(std::string_view p) : p_(p) {}
  template <typename T>
  bool get(T* v) {
    if (p_.size() - off_ < sizeof(T)) return false;
    std::memcpy(v, p_.data() + off_, sizeof(T));
    off_ += sizeof(T);
    return true;
  }
  std::size_t remaining() const { return p_.size() - off_; }
  std::string_view rest() const { return p_.substr(off_); }

 private:
  std::string_view p_;
  std::size_t off_ = 0;
};

std::string encode(const RecordItem& item) {
  std::string s;
  put<std::uint64_t>(s, item.index);
  put<std::int64_t>(s, item.capture_ns);
  switch (item.type) {
    case RecordType::kPose:
      put<std::uint32_t>(s, static_cast<std::uint32_t>(item.channels.size()));
      for (double v : item.channels) put<double>(s, v);
      break;
    case RecordType::kMarkers: {
      const auto& m = item.markers->markers;
      put<std::uint32_t>(s, static_cast<std::uint32_t>(m.size()));
      for (const auto& mk : m) {
        put<std::uint32_t>(s, mk.id);
        put<float>(s, mk.position.x());
        put<float>(s, mk.position.y());
        put<float>(s, mk.position.z());
        put<float>(s, mk.residual);
      }
      break;
    }
    case RecordType::kToon:
      if (item.jpeg) s.append(*item.jpeg);
      break;
    default: break;
  }
  return s;
}

std::string utc_stamp(const char* fmt) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, fmt, &tm);
  return buf;
}

Status errno_status(const std::string& what, const std::filesystem::path& p) {
  return {Status::Code::kIo, what + " " + p.string() + ": " + std::strerror(errno)};
}

// fsync(2) of a file or a folder (a rename is durable once its folder is synced).
Status fsync_path(const std::filesystem::path& p, bool directory) {
  const int fd = ::open(p.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return errno_status("cannot open", p);
  const int rc = ::fsync(fd);
  const int e = errno;
  ::close(fd);
  errno = e;
  if (rc != 0) return errno_status("cannot sync", p);
  return Status::ok();
}

Status rename_checked(const std::filesystem::path& from, const std::filesystem::path& to) {
  std::error_code ec;
  std::filesystem::rename(from, to, ec);
  if (ec) return {Status::Code::kIo, "cannot rename " + from.string() + ": " + ec.message()};
  return Status::ok();
}

Status write_text_file(const std::filesystem::path& p, const std::string& text) {
  const auto tmp = std::filesystem::path(p.string() + ".part");
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return errno_status("cannot create", tmp);
  std::size_t off = 0;
  Status st;
  while (off < text.size()) {
    const ssize_t n = ::write(fd, text.data() + off, text.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      st = errno_status("cannot write", tmp);
      break;
    }
    off += static_cast<std::size_t>(n);
  }
  if (st && ::fdatasync(fd) != 0) st = errno_status("cannot sync", tmp);
  if (::close(fd) != 0 && st) st = errno_status("cannot close", tmp);
  if (st) st = rename_checked(tmp, p);
  if (!st) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
  }
  return st;
}

// The BVH and C3D writers throw on a failed write (std::ofstream): the errno of that write
// says why (ENOSPC, EFBIG).
Status writer_error(const std::exception& e) {
  const int err = errno;
  std::string m = e.what();
  if (err != 0) m += std::string(": ") + std::strerror(err);
  return {Status::Code::kIo, m};
}

// A held pose fills at most this much of a gap in the source's frame indices; a larger jump
// (or one backwards: a restarted stream) is a discontinuity, marked in take.json.
constexpr double kMaxFillSeconds = 60.0;

}  // namespace

Status finalise_take(const std::filesystem::path& take_dir, const FinaliseOptions& options,
                     nlohmann::json* summary) {
  namespace fs = std::filesystem;
  auto logger = log::get("recorder");
  const auto journal = take_dir / kJournalFile;
  std::error_code ec;
  if (!fs::exists(journal, ec)) {
    return {Status::Code::kNotFound, take_dir.string() + ": no " + kJournalFile + " to finalise"};
  }
  JournalLock lock;
  if (Status s = lock.acquire(journal); !s) return s;
  if (options.total) options.total->store(fs::file_size(journal, ec));

  nlohmann::json header;
  nlohmann::json end_stats;
  motion::Skeleton skeleton;
  double frame_time = 1.0 / 120.0;
  double video_fps = 30.0;
  std::unique_ptr<motion::BvhWriter> bvh;
  MjpegAviWriter avi;
  std::uint64_t poses = 0, bad_poses = 0, toon = 0, bad_toon = 0, marker_frames = 0;
  std::uint64_t journal_toon = 0, journal_markers = 0;  // what the journal held
  std::int64_t first_ns = 0, last_ns = 0;
  std::string problem;
  Status io;  // the first failed write
  const auto bvh_part = take_dir / "take.bvh.part";
  const auto avi_part = take_dir / "toon.part.avi";
  const auto c3d_part = take_dir / "markers.c3d.part";
  const auto png_part = take_dir / "toon.part";
  auto remove_parts = [&] {
    bvh.reset();
    std::error_code e;
    fs::remove(bvh_part, e);
    fs::remove(avi_part, e);
    fs::remove(c3d_part, e);
    fs::remove_all(png_part, e);
  };
  std::unique_ptr<motion::C3dWriter> c3d;
  std::size_t marker_columns = 0;
  std::vector<double> xyz;
  std::vector<std::uint8_t> valid;
  std::vector<float> residuals;
  bool header_seen = false;

  // The timeline: one BVH frame per source frame index from the first pose's on.
  std::uint64_t next_index = 0, last_index = 0;
  std::int64_t max_fill = 0;
  std::vector<double> held;  // the last pose, for a gap
  std::uint64_t filled = 0;
  nlohmann::json gaps = nlohmann::json::array();
  nlohmann::json discontinuities = nlohmann::json::array();
  std::uint64_t c3d_filled = 0, c3d_late = 0;
  // The video, aligned to the BVH by capture time: slot k shows t0 + k / video_fps.
  std::uint64_t next_slot = 0, video_held = 0, video_merged = 0, video_early = 0;
  std::string held_jpeg;
  cv::Mat held_image;
  bool video_full = false;

  auto c3d_invalid_frame = [&] {
    xyz.assign(3 * marker_columns, 0.0);
    valid.assign(marker_columns, 0);
    residuals.assign(marker_columns, -1.0f);
    c3d->append(xyz, valid, residuals);
  };
  auto write_video_frame = [&](std::string_view jpeg, const cv::Mat& img) -> bool {
    if (options.video == "png") {
      char name[32];
      std::snprintf(name, sizeof name, "%06llu.png", static_cast<unsigned long long>(next_slot));
      const auto f = png_part / name;
      if (!cv::imwrite(f.string(), img)) {
        io = {Status::Code::kIo, "cannot write " + f.string()};
        return false;
      }
      if (Status s = fsync_path(f, false); !s) {
        io = s;
        return false;
      }
    } else {
      if (!avi.is_open()) {
        int w = 0, h = 0;
        if (!jpeg_size(jpeg, &w, &h)) return false;
        if (Status s = avi.open(avi_part, w, h, video_fps); !s) {
          io = s;
          return false;
        }
      }
      if (Status s = avi.add(jpeg); !s) {
        if (s.code() == Status::Code::kUnsupported) {
          video_full = true;  // AVI 1.0 is full: the rest is not in the video
          return false;
        }
        io = s;
        return false;
      }
    }
    ++next_slot;
    ++toon;
    return true;
  };

  JournalReadResult rr;
  JournalReadControl control{options.cancel, options.position};
  try {
    rr = read_journal(
        journal,
        [&](RecordType type, std::string_view payload) {
          if (!problem.empty() || !io.is_ok()) return;
          if (!header_seen) {
            if (type != RecordType::kHeader) {
              problem = "the journal does not start with a header record";
              return;
            }
            header_seen = true;
            try {
              header = nlohmann::json::parse(payload);
              frame_time = header.at("frame_time").get<double>();
              video_fps = header.value("video_fps", 30.0);
              max_fill = static_cast<std::int64_t>(kMaxFillSeconds / frame_time);
              const std::string h = header.at("bvh_hierarchy").get<std::string>();
              skeleton = motion::parse_bvh(h, (take_dir / "header").string()).skeleton;
            } catch (const std::exception& e) {
              problem = std::string("bad header record: ") + e.what();
              return;
            }
            try {
              errno = 0;
              bvh = std::make_unique<motion::BvhWriter>(bvh_part, skeleton, frame_time);
              const auto labels = header.value("marker_labels", std::vector<std::string>{});
              if (options.markers && !labels.empty()) {
                marker_columns = labels.size();
                c3d = std::make_unique<motion::C3dWriter>(
                    c3d_part, labels, header.value("marker_rate_hz", 1.0 / frame_time), "mm");
              }
              if (options.video == "png") {
                fs::remove_all(png_part, ec);
                fs::create_directories(png_part, ec);
                if (ec) io = {Status::Code::kIo, "cannot create " + png_part.string()};
              }
            } catch (const std::exception& e) {
              io = writer_error(e);
            }
            return;
          }
          if (type == RecordType::kEnd) {
            end_stats = nlohmann::json::parse(payload, nullptr, false);
            return;
          }
          Cursor c(payload);
          std::uint64_t index = 0;
          std::int64_t ns = 0;
          if (!c.get(&index) || !c.get(&ns)) return;
          try {
            errno = 0;
            if (type == RecordType::kPose) {
              std::uint32_t n = 0;
              if (!c.get(&n) || n != static_cast<std::uint32_t>(skeleton.channel_count()) ||
                  c.remaining() != n * sizeof(double)) {
                ++bad_poses;
                return;
              }
              std::vector<double> frame(n);
              for (auto& v : frame) c.get(&v);
              if (poses > 0 && index != next_index) {
                const auto jump = static_cast<std::int64_t>(index - next_index);
                if (index > next_index && jump <= max_fill) {
                  gaps.push_back(
                      {{"frame", poses}, {"frames", jump}, {"source_index", next_index}});
                  for (std::int64_t k = 0; k < jump; ++k) bvh->append(held);
                  poses += static_cast<std::uint64_t>(jump);
                  filled += static_cast<std::uint64_t>(jump);
                } else {
                  discontinuities.push_back(
                      {{"frame", poses}, {"source_index", index}, {"expected", next_index}});
                }
              }
              bvh->append(frame);
              held = std::move(frame);
              if (poses == 0) first_ns = ns;
              last_ns = ns;
              last_index = index;
              next_index = index + 1;
              ++poses;
            } else if (type == RecordType::kToon) {
              ++journal_toon;
              if (options.video == "none" || video_full || poses == 0) {
                if (poses == 0) ++video_early;
                return;
              }
              const std::string_view bytes = c.rest();
              cv::Mat img;
              if (options.video == "png") {
                img = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1,
                                           const_cast<char*>(bytes.data())),
                                   cv::IMREAD_COLOR);
                if (img.empty()) {
                  ++bad_toon;
                  return;
                }
              } else {
                int w = 0, h = 0;
                if (!jpeg_size(bytes, &w, &h) ||
                    (avi.is_open() && (w != avi.width() || h != avi.height()))) {
                  ++bad_toon;
                  return;
                }
              }
              const double at = static_cast<double>(ns - first_ns) * 1e-9 * video_fps;
              if (at < -0.5) {
                ++video_early;
                return;
              }
              const auto slot = static_cast<std::uint64_t>(std::llround(std::max(0.0, at)));
              if (slot < next_slot) {
                ++video_merged;  // two toon frames in one video frame's time
                return;
              }
              // A gap: hold the last picture (the first one before any).
              const std::uint64_t fill_limit =
                  next_slot + static_cast<std::uint64_t>(kMaxFillSeconds * video_fps);
              while (next_slot < slot && next_slot < fill_limit) {
                const bool first = held_jpeg.empty();
                if (!write_video_frame(first ? bytes : std::string_view(held_jpeg),
                                       first ? img : held_image))
                  return;
                ++video_held;
              }
              if (next_slot < slot) next_slot = slot;  // a discontinuity: no fill
              if (!write_video_frame(bytes, img)) return;
              held_jpeg.assign(bytes);
              held_image = img;
            } else if (type == RecordType::kMarkers) {
              ++journal_markers;
              if (!c3d) return;
              std::uint32_t n = 0;
              if (!c.get(&n) || c.remaining() != std::size_t{n} * 20) return;
              // The marker frame of the BVH frame of the same source index.
              if (poses > 0 && index >= last_index && index - last_index <= 1) {
                const std::uint64_t target = poses - 1 + (index - last_index);
                while (static_cast<std::uint64_t>(c3d->frames_written()) < target) {
                  c3d_invalid_frame();
                  ++c3d_filled;
                }
                if (static_cast<std::uint64_t>(c3d->frames_written()) > target) {
                  ++c3d_late;
                  return;
                }
              }
              xyz.assign(3 * marker_columns, 0.0);
              valid.assign(marker_columns, 0);
              residuals.assign(marker_columns, -1.0f);
              for (std::uint32_t k = 0; k < n; ++k) {
                std::uint32_t id = 0;
                float x = 0, y = 0, z = 0, res = 0;
                c.get(&id), c.get(&x), c.get(&y), c.get(&z), c.get(&res);
                if (id >= marker_columns || res < 0) continue;  // unknown id or occluded
                // Metres in the stage frame; C3D in millimetres.
                xyz[3 * id] = 1000.0 * x;
                xyz[3 * id + 1] = 1000.0 * y;
                xyz[3 * id + 2] = 1000.0 * z;
                valid[id] = 1;
                residuals[id] = res;
              }
              c3d->append(xyz, valid, residuals);
              ++marker_frames;
            }
          } catch (const std::exception& e) {  // the BVH or C3D writer: a failed write
            io = writer_error(e);
          }
        },
        control);
  } catch (const std::exception& e) {
    remove_parts();
    return {Status::Code::kInvalidArgument, e.what()};
  }
  if (!header_seen && problem.empty()) problem = "the journal holds no header record";
  if (!problem.empty()) {
    remove_parts();
    return {Status::Code::kInvalidArgument, journal.string() + ": " + problem};
  }
  if (rr.cancelled) {
    remove_parts();
    return {Status::Code::kBusy, take_dir.string() +
                                     ": finishing interrupted; the journal stays for `toonstage "
                                     "recover`"};
  }
  // The end of the timeline: the video and the markers as long as the BVH.
  const auto video_slots =
      static_cast<std::uint64_t>(std::llround(static_cast<double>(poses) * frame_time * video_fps));
  try {
    while (io.is_ok() && !held_jpeg.empty() && !video_full && next_slot < video_slots) {
      if (!write_video_frame(held_jpeg, held_image)) break;
      ++video_held;
    }
    while (io.is_ok() && c3d && static_cast<std::uint64_t>(c3d->frames_written()) < poses) {
      c3d_invalid_frame();
      ++c3d_filled;
    }
    if (io.is_ok()) bvh->finish();
    if (io.is_ok() && c3d) c3d->finish();
  } catch (const std::exception& e) {
    io = writer_error(e);
  }
  if (io.is_ok() && avi.is_open()) io = avi.finish();
  // Durable before the journal goes: each file, then the renames, then the folder.
  std::vector<std::pair<fs::path, fs::path>> moves{{bvh_part, take_dir / "take.bvh"}};
  if (c3d) moves.emplace_back(c3d_part, take_dir / "markers.c3d");
  if (toon > 0 && options.video == "avi") moves.emplace_back(avi_part, take_dir / "toon.avi");
  for (const auto& m : moves) {
    if (!io.is_ok()) break;
    io = fsync_path(m.first, false);
  }
  if (toon == 0) fs::remove_all(png_part, ec);  // a PNG take with no toon frame
  if (io.is_ok() && toon > 0 && options.video == "png") {
    io = fsync_path(png_part, true);
    fs::remove_all(take_dir / "toon", ec);
    if (io.is_ok()) io = rename_checked(png_part, take_dir / "toon");
  }
  for (const auto& m : moves) {
    if (!io.is_ok()) break;
    io = rename_checked(m.first, m.second);
  }
  if (io.is_ok()) io = fsync_path(take_dir, true);
  if (!io.is_ok()) {
    remove_parts();
    logger->error("take {}: {} (the journal is kept)", take_dir.string(), io.message());
    return {io.code(), io.message() + " (the journal is kept for `toonstage recover`)"};
  }
  c3d.reset();

  nlohmann::json s = nlohmann::json::object();
  s["take"] = header.value("name", take_dir.filename().string());
  s["files"] = nlohmann::json::object();
  s["files"]["bvh"] = "take.bvh";
  if (toon > 0 && options.video == "avi") s["files"]["video"] = "toon.avi";
  if (toon > 0 && options.video == "png") s["files"]["video"] = "toon/";
  s["frames"] = poses;
  s["frame_time"] = frame_time;
  s["duration_s"] = poses > 1 ? static_cast<double>(poses - 1) * frame_time : 0.0;
  s["capture_span_s"] = poses > 1 ? static_cast<double>(last_ns - first_ns) * 1e-9 : 0.0;
  // The timeline: held poses fill gaps in the source's frame indices.
  s["timeline"] = {{"filled_frames", filled},
                   {"gaps", gaps},
                   {"discontinuities", discontinuities},
                   {"video_fps", video_fps},
                   {"video_held_frames", video_held},
                   {"video_merged_frames", video_merged},
                   {"video_early_frames", video_early},
                   {"video_truncated", video_full},
                   {"marker_filled_frames", c3d_filled},
                   {"marker_late_frames", c3d_late}};
  s["toon_frames"] = toon;  // written (none with video "none"), held frames included
  s["marker_frames"] = marker_frames + c3d_filled;  // C3D frames, occluded ones in gaps included
  s["journal_toon_frames"] = journal_toon;          // held by the journal, written or not
  s["journal_marker_frames"] = journal_markers;
  s["video"] = options.video;
  s["bad_records"] = bad_poses + bad_toon;
  s["recovered"] = !rr.clean_end;
  const bool keep_journal = !rr.tail_problem.empty();
  s["journal"] = {{"records", rr.records},
                  {"valid_bytes", rr.valid_bytes},
                  {"end_bytes", rr.end_bytes},
                  {"file_bytes", rr.file_bytes},
                  {"skipped_bytes", rr.skipped_bytes},
                  {"resyncs", rr.resyncs},
                  {"tail", rr.tail_problem},
                  {"kept", keep_journal}};
  if (!end_stats.is_discarded() && !end_stats.is_null()) s["stats"] = end_stats;
  s["meta"] = header.value("meta", nlohmann::json::object());
  s["started_utc"] = header.value("started_utc", "");
  s["finalised_utc"] = utc_stamp("%Y-%m-%dT%H:%M:%SZ");
  s["toonstage_version"] = kVersion;
  if (marker_columns > 0) s["files"]["markers"] = "markers.c3d";
  io = write_text_file(take_dir / "take.json", s.dump(2) + "\n");
  if (io.is_ok()) io = fsync_path(take_dir, true);
  if (!io.is_ok()) {
    logger->error("take {}: {} (the journal is kept)", take_dir.string(), io.message());
    return {io.code(), io.message() + " (the journal is kept for `toonstage recover`)"};
  }
  if (keep_journal) {
    logger->warn("take {}: the journal's intact records end before its end ({}); it is kept",
                 s["take"].get<std::string>(), rr.tail_problem);
  } else {
    if (!fs::remove(journal, ec) || ec) {
      logger->warn("take {}: cannot remove {}: {}", s["take"].get<std::string>(), journal.string(),
                   ec.message());
    } else if (Status d = fsync_path(take_dir, true); !d) {
      logger->warn("{}", d.message());
    }
  }
  logger->info("take {}: {}", s["take"].get<std::string>(), describe_finalised(s));
  if (summary) *summary = std::move(s);
  return Status::ok();
}

std::string describe_finalised(const nlohmann::json& s) {
  const auto n = [&](const char* key) { return std::to_string(s.value(key, std::uint64_t{0})); };
  char duration[32];
  std::snprintf(duration, sizeof duration, "%.2f", s.value("duration_s", 0.0));
  std::string out = n("frames") + " frames (" + duration +
                    " s); toon frames: " + n("journal_toon_frames") + " in the journal, " +
                    n("toon_frames") + " written";
  const std::string video = s.value("video", std::string());
  if (video == "none") {
    out += " (video none)";
  } else if (s.contains("files") && s["files"].contains("video")) {
    out += " to " + s["files"]["video"].get<std::string>();
  }
  out += "; marker frames: " + n("journal_marker_frames") + " in the journal, " +
         n("marker_frames") + " written";
  if (s.contains("files") && s["files"].contains("markers")) out += " to markers.c3d";
  if (s.contains("timeline")) {
    const auto filled = s["timeline"].value("filled_frames", std::uint64_t{0});
    if (filled > 0) out += "; " + std::to_string(filled) + " frames held over gaps";
  }
  if (s.value("recovered", false)) out += "; recovered from an unfinished journal";
  return out;
}

struct Recorder::Take {
  std::string name;
  std::filesystem::path dir;
  stage::Nanos started_ns = 0;
  std::atomic<stage::Nanos> stopped_ns{0};
  std::shared_ptr<BoundedQueue<RecordItemPtr>> queue;
  JournalWriter journal;  // the writer thread's only
  std::thread writer;     // journals the queue; ends with the End record and the close
  std::thread finisher;   // joins the writer, then finalise_take()
  std::atomic<std::uint64_t> poses{0}, marker_frames{0}, toon_frames{0}, write_errors{0};
  std::atomic<bool> expired{false};
  std::atomic<bool> failed{false};  // a journal write failed: the writer discards the rest
  std::atomic<bool> cancel{false};  // shutdown(): stop finishing, keep the journal
  std::atomic<bool> done{false};    // the finisher has returned
  std::atomic<std::uint64_t> position{0}, total{0};
  std::mutex m;  // guards error
  std::string error;
};

Recorder::Recorder(RecorderOptions options) : options_(std::move(options)) {}

Recorder::~Recorder() {
  shutdown();
}

bool Recorder::finishing() const {
  std::lock_guard lock(mutex_);
  for (const auto& t : finishing_) {
    if (!t->done) return true;
  }
  return false;
}

void Recorder::reap_locked() {
  for (auto it = finishing_.begin(); it != finishing_.end();) {
    if ((*it)->done) {
      if ((*it)->finisher.joinable()) (*it)->finisher.join();
      it = finishing_.erase(it);
    } else {
      ++it;
    }
  }
}

Status Recorder::start(const std::string& name, const TakeSetup& setup, nlohmann::json* info) {
  std::lock_guard lock(mutex_);
  if (live_) return {Status::Code::kBusy, "take '" + live_->name + "' is already recording"};
  reap_locked();
  const std::string take = name.empty() ? utc_stamp("take-%Y%m%d-%H%M%S") : name;
  if (!is_safe_take_name(take)) {
    return {Status::Code::kInvalidArgument,
            "take names are 1-64 characters of [A-Za-z0-9._-], not starting with '.'"};
  }
  std::error_code ec;
  std::filesystem::create_directories(options_.directory, ec);
  const auto dir = options_.directory / take;
  if (!std::filesystem::create_directory(dir, ec)) {
    return {Status::Code::kBusy, ec ? "cannot create " + dir.string() + ": " + ec.message()
                                    : "take '" + take + "' exists already"};
  }
  auto t = std::make_shared<Take>();
  if (Status s = t->journal.open(dir / kJournalFile); !s) return s;

  motion::MotionClip empty;
  empty.skeleton = setup.skeleton;
  empty.frame_time = setup.frame_time;
  empty.channels.resize(0, setup.skeleton.channel_count());
  nlohmann::json h{{"name", take},
                   {"frame_time", setup.frame_time},
                   {"video_fps", setup.video_fps},
                   {"marker_rate_hz", setup.marker_rate_hz},
                   {"marker_labels", setup.marker_labels},
                   {"bvh_hierarchy", motion::to_bvh_string(empty)},
                   {"started_utc", utc_stamp("%Y-%m-%dT%H:%M:%SZ")},
                   {"meta", setup.meta}};
  Status s = t->journal.append(RecordType::kHeader, h.dump());
  if (s) s = t->journal.sync();
  if (s) s = fsync_path(dir, true);
  if (!s) {
    (void)t->journal.close();
    std::filesystem::remove_all(dir, ec);
    return s;
  }
  t->dir = dir;
  t->name = take;
  t->started_ns = stage::monotonic_now_ns();
  t->queue = std::make_shared<BoundedQueue<RecordItemPtr>>(options_.queue_frames);
  t->writer = std::thread([this, p = t.get()] { run(p); });
  live_ = t;
  recording_ = true;
  last_error_.clear();
  log::get("recorder")->info("take '{}' started in {}", take, dir.string());
  if (info) *info = {{"take", take}, {"path", dir.string()}};
  return Status::ok();
}

void Recorder::run(Take* t) {
  using namespace std::chrono;
  auto logger = log::get("recorder");
  auto last_sync = steady_clock::now();
  const auto flush = milliseconds(options_.flush_interval_ms);
  auto fail = [&](const Status& s) {
    if (t->write_errors++ == 0) {
      t->failed = true;
      std::lock_guard lock(t->m);
      t->error = s.message();
      logger->error("take '{}': {}", t->name, s.message());
    }
  };
  while (true) {
    auto item = t->queue->pop(milliseconds(50));
    if (item && *item) {
      if (t->failed) continue;  // after a failed write nothing more goes to the journal
      const Status s = t->journal.append((*item)->type, encode(**item));
      if (!s) {
        fail(s);
      } else {
        switch ((*item)->type) {
          case RecordType::kPose: ++t->poses; break;
          case RecordType::kMarkers: ++t->marker_frames; break;
          case RecordType::kToon: ++t->toon_frames; break;
          default: break;
        }
      }
    } else if (t->queue->closed()) {
      break;  // closed and drained
    }
    if (!t->failed && steady_clock::now() - last_sync >= flush) {
      if (Status s = t->journal.sync(); !s) fail(s);
      last_sync = steady_clock::now();
    }
    const double elapsed = static_cast<double>(stage::monotonic_now_ns() - t->started_ns) * 1e-9;
    if (elapsed > options_.max_seconds && !t->expired) {
      t->expired = true;  // poll() stops the take
    }
  }
  const auto counters = t->queue->counters();
  const stage::Nanos stopped = t->stopped_ns ? t->stopped_ns.load() : stage::monotonic_now_ns();
  nlohmann::json stats{{"poses", t->poses.load()},
                       {"marker_frames", t->marker_frames.load()},
                       {"toon_frames", t->toon_frames.load()},
                       {"queue_dropped", counters.dropped},
                       {"write_errors", t->write_errors.load()},
                       {"seconds", static_cast<double>(stopped - t->started_ns) * 1e-9}};
  if (!t->failed) {
    if (Status s = t->journal.append(RecordType::kEnd, stats.dump()); !s) fail(s);
  }
  if (Status s = t->journal.close(); !s) fail(s);
}

void Recorder::submit(RecordItemPtr item) {
  if (!recording_) return;
  std::shared_ptr<BoundedQueue<RecordItemPtr>> q;
  {
    std::lock_guard lock(mutex_);
    if (live_) q = live_->queue;
  }
  if (q) q->push(std::move(item));
}

void Recorder::poll() {
  std::string name, why;
  {
    std::lock_guard lock(mutex_);
    reap_locked();
    if (!live_ || !(live_->expired || live_->failed)) return;
    name = live_->name;
    if (live_->failed) {
      std::lock_guard l(live_->m);
      why = "a journal write failed: " + live_->error;
    } else {
      why = "recorder.max_seconds reached";
    }
  }
  log::get("recorder")->warn("take '{}' stops: {}", name, why);
  {
    std::lock_guard lock(mutex_);
    last_error_ = "take '" + name + "' stopped: " + why;
  }
  (void)stop(nullptr);
}

Status Recorder::stop(nlohmann::json* summary) {
  std::shared_ptr<Take> t;
  {
    std::lock_guard lock(mutex_);
    if (!live_) return {Status::Code::kNotFound, "no take is recording"};
    t = std::move(live_);
    live_.reset();
    recording_ = false;
    t->stopped_ns = stage::monotonic_now_ns();
    t->queue->close();
    FinaliseOptions fo = options_.finalise;
    fo.cancel = &t->cancel;
    fo.position = &t->position;
    fo.total = &t->total;
    t->finisher = std::thread([this, t, fo] {
      if (t->writer.joinable()) t->writer.join();
      nlohmann::json s;
      Status st;
      if (t->cancel) {
        st = {Status::Code::kBusy,
              "not finished (shutdown); `toonstage recover " + t->dir.string() + "` finishes it"};
      } else {
        st = finalise_take(t->dir, fo, &s);
      }
      {
        std::lock_guard lock(mutex_);
        last_result_ = st;
        if (st) {
          s["path"] = t->dir.string();
          last_summary_ = s;
          std::lock_guard l(t->m);
          if (!t->error.empty()) last_error_ = "take '" + t->name + "': " + t->error;
        } else {
          std::lock_guard l(t->m);
          last_error_ = "take '" + t->name +
                        "': " + (t->error.empty() ? "" : "stopped: " + t->error + "; then ") +
                        st.message();
          last_summary_ = {{"take", t->name}, {"path", t->dir.string()}, {"error", st.message()}};
          if (t->cancel) {
            log::get("recorder")->warn("take '{}': {}", t->name, st.message());
          } else {
            log::get("recorder")->error("take '{}': {}", t->name, st.message());
          }
        }
      }
      t->done = true;
      t->done.notify_all();
    });
    finishing_.push_back(t);
  }
  log::get("recorder")->info("take '{}' stopped; finishing in the background", t->name);
  if (summary) *summary = {{"take", t->name}, {"path", t->dir.string()}, {"state", "finishing"}};
  return Status::ok();
}

Status Recorder::wait_finished(nlohmann::json* summary) {
  std::vector<std::shared_ptr<Take>> pending;
  {
    std::lock_guard lock(mutex_);
    pending = finishing_;
  }
  for (const auto& t : pending) t->done.wait(false);
  std::lock_guard lock(mutex_);
  reap_locked();
  if (summary) *summary = last_summary_;
  return last_result_;
}

void Recorder::shutdown() {
  std::vector<std::shared_ptr<Take>> all;
  {
    std::lock_guard lock(mutex_);
    if (live_) {
      live_->cancel = true;  // ends its journal, leaves the finishing to `toonstage recover`
      log::get("recorder")->info("take '{}': journal closed for `toonstage recover`", live_->name);
    }
    for (const auto& t : finishing_) t->cancel = true;
  }
  if (recording_) (void)stop(nullptr);
  {
    std::lock_guard lock(mutex_);
    all = finishing_;
  }
  for (const auto& t : all) t->done.wait(false);
  std::lock_guard lock(mutex_);
  reap_locked();
}

nlohmann::json Recorder::status() const {
  std::lock_guard lock(mutex_);
  nlohmann::json j{{"recording", live_ != nullptr},
                   {"directory", options_.directory.string()},
                   {"take", live_ ? live_->name : ""},
                   {"frames", live_ ? live_->poses.load() : 0},
                   {"toon_frames", live_ ? live_->toon_frames.load() : 0},
                   {"write_errors", live_ ? live_->write_errors.load() : 0}};
  if (live_) j["queue_dropped"] = live_->queue->counters().dropped;
  nlohmann::json fin = nlohmann::json::array();
  for (const auto& t : finishing_) {
    if (t->done) continue;
    const auto total = t->total.load();
    const double progress =
        total > 0 ? std::min(1.0, static_cast<double>(t->position.load()) / total) : 0.0;
    fin.push_back({{"take", t->name}, {"state", "finishing"}, {"progress", progress}});
  }
  j["finishing"] = fin;
  j["state"] = live_ ? "recording" : (fin.empty() ? "idle" : "finishing");
  if (!last_error_.empty()) j["last_error"] = last_error_;
  if (!last_summary_.is_null()) j["last_take"] = last_summary_.value("take", "");
  return j;
}

nlohmann::json Recorder::list() const {
  std::vector<std::filesystem::path> live;
  std::vector<std::filesystem::path> finishing;
  {
    std::lock_guard lock(mutex_);
    if (live_) live.push_back(live_->dir);
    for (const auto& t : finishing_) {
      if (!t->done) finishing.push_back(t->dir);
    }
  }
  const auto has = [](const std::vector<std::filesystem::path>& v, const std::filesystem::path& p) {
    return std::find(v.begin(), v.end(), p) != v.end();
  };
  nlohmann::json out = nlohmann::json::array();
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(options_.directory, ec)) {
    if (!e.is_directory()) continue;
    nlohmann::json t{{"name", e.path().filename().string()}};
    if (has(live, e.path())) {
      t["state"] = "recording";
    } else if (has(finishing, e.path())) {
      t["state"] = "finishing";
    } else if (std::filesystem::exists(e.path() / "take.json")) {
      t["state"] = "finished";
      std::ifstream in(e.path() / "take.json");
      auto j = nlohmann::json::parse(in, nullptr, false);
      if (!j.is_discarded()) {
        t["frames"] = j.value("frames", 0);
        t["duration_s"] = j.value("duration_s", 0.0);
        if (j.contains("journal") && j["journal"].value("kept", false)) t["journal_kept"] = true;
      }
    } else if (std::filesystem::exists(e.path() / kJournalFile)) {
      t["state"] = "unfinished";
    } else {
      continue;
    }
    out.push_back(std::move(t));
  }
  return out;
}

}  // namespace toonstage::host
