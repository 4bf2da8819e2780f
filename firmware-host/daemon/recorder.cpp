#include "firmware-host/daemon/recorder.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>

#include "core/common/log.hpp"
#include "core/common/version.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "firmware-host/daemon/auth.hpp"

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

Status write_text_file(const std::filesystem::path& p, const std::string& text) {
  const auto tmp = p.string() + ".part";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out.flush()) return {Status::Code::kIo, "cannot write " + tmp};
  }
  std::error_code ec;
  std::filesystem::rename(tmp, p, ec);
  if (ec) return {Status::Code::kIo, "cannot rename " + tmp + ": " + ec.message()};
  return Status::ok();
}

}  // namespace

Status finalise_take(const std::filesystem::path& take_dir, const FinaliseOptions& options,
                     nlohmann::json* summary) {
  auto logger = log::get("recorder");
  const auto journal = take_dir / kJournalFile;
  std::error_code ec;
  if (!std::filesystem::exists(journal, ec)) {
    return {Status::Code::kNotFound, take_dir.string() + ": no " + kJournalFile + " to finalise"};
  }
  nlohmann::json header;
  nlohmann::json end_stats;
  motion::Skeleton skeleton;
  double frame_time = 1.0 / 120.0;
  double video_fps = 30.0;
  std::unique_ptr<motion::BvhWriter> bvh;
  cv::VideoWriter video;
  std::uint64_t poses = 0, bad_poses = 0, toon = 0, bad_toon = 0, marker_frames = 0;
  std::uint64_t journal_toon = 0, journal_markers = 0;  // what the journal held
  std::int64_t first_ns = 0, last_ns = 0;
  std::string problem;
  const auto bvh_part = take_dir / "take.bvh.part";
  const auto avi_part = take_dir / "toon.part.avi";
  const auto c3d_part = take_dir / "markers.c3d.part";
  std::unique_ptr<motion::C3dWriter> c3d;
  std::size_t marker_columns = 0;
  std::vector<double> xyz;
  std::vector<std::uint8_t> valid;
  std::vector<float> residuals;
  bool header_seen = false;

  JournalReadResult rr;
  try {
    rr = read_journal(journal, [&](RecordType type, std::string_view payload) {
      if (!problem.empty()) return;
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
          const std::string h = header.at("bvh_hierarchy").get<std::string>();
          skeleton = motion::parse_bvh(h, (take_dir / "header").string()).skeleton;
          bvh = std::make_unique<motion::BvhWriter>(bvh_part, skeleton, frame_time);
          const auto labels = header.value("marker_labels", std::vector<std::string>{});
          if (options.markers && !labels.empty()) {
            marker_columns = labels.size();
            c3d = std::make_unique<motion::C3dWriter>(
                c3d_part, labels, header.value("marker_rate_hz", 1.0 / frame_time), "mm");
          }
        } catch (const std::exception& e) {
          problem = std::string("bad header record: ") + e.what();
        }
        return;
      }
      Cursor c(payload);
      std::uint64_t index = 0;
      std::int64_t ns = 0;
      if (type == RecordType::kEnd) {
        end_stats = nlohmann::json::parse(payload, nullptr, false);
        return;
      }
      if (!c.get(&index) || !c.get(&ns)) return;
      if (type == RecordType::kPose) {
        std::uint32_t n = 0;
        if (!c.get(&n) || n != static_cast<std::uint32_t>(skeleton.channel_count()) ||
            c.remaining() != n * sizeof(double)) {
          ++bad_poses;
          return;
        }
        std::vector<double> frame(n);
        for (auto& v : frame) c.get(&v);
        bvh->append(frame);
        if (poses == 0) first_ns = ns;
        last_ns = ns;
        ++poses;
      } else if (type == RecordType::kToon) {
        ++journal_toon;
        if (options.video == "none") return;
        const std::string_view bytes = c.rest();
        cv::Mat img = cv::imdecode(
            cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
            cv::IMREAD_COLOR);
        if (img.empty()) {
          ++bad_toon;
          return;
        }
        if (options.video == "png") {
          std::filesystem::create_directories(take_dir / "toon");
          char name[32];
          std::snprintf(name, sizeof name, "%06llu.png", static_cast<unsigned long long>(toon));
          cv::imwrite((take_dir / "toon" / name).string(), img);
        } else {
          if (!video.isOpened()) {
            video.open(avi_part.string(), cv::CAP_OPENCV_MJPEG,
                       cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), video_fps, img.size());
            if (!video.isOpened()) {
              problem = "cannot open the video writer for " + avi_part.string();
              return;
            }
          }
          video.write(img);
        }
        ++toon;
      } else if (type == RecordType::kMarkers) {
        ++journal_markers;
        if (!c3d) return;
        std::uint32_t n = 0;
        if (!c.get(&n) || c.remaining() != std::size_t{n} * 20) return;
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
    });
  } catch (const std::exception& e) {
    return {Status::Code::kInvalidArgument, e.what()};
  }
  if (!header_seen && problem.empty()) problem = "the journal holds no header record";
  if (!problem.empty()) {
    std::filesystem::remove(bvh_part, ec);
    return {Status::Code::kInvalidArgument, journal.string() + ": " + problem};
  }
  try {
    bvh->finish();
  } catch (const std::exception& e) {
    return {Status::Code::kIo, e.what()};
  }
  bvh.reset();
  std::filesystem::rename(bvh_part, take_dir / "take.bvh", ec);
  if (ec) return {Status::Code::kIo, "cannot rename " + bvh_part.string() + ": " + ec.message()};
  if (c3d) {
    try {
      c3d->finish();
      c3d.reset();
      std::filesystem::rename(c3d_part, take_dir / "markers.c3d", ec);
    } catch (const std::exception& e) {
      return {Status::Code::kIo, e.what()};
    }
  }
  if (video.isOpened()) {
    video.release();
    std::filesystem::rename(avi_part, take_dir / "toon.avi", ec);
  }

  nlohmann::json s = nlohmann::json::object();
  s["take"] = header.value("name", take_dir.filename().string());
  s["files"] = nlohmann::json::object();
  s["files"]["bvh"] = "take.bvh";
  if (toon > 0 && options.video == "avi") s["files"]["video"] = "toon.avi";
  if (toon > 0 && options.video == "png") s["files"]["video"] = "toon/";
  s["frames"] = poses;
  s["frame_time"] = frame_time;
  s["duration_s"] = poses > 1 ? static_cast<double>(last_ns - first_ns) * 1e-9 : 0.0;
  s["toon_frames"] = toon;  // written (none with video "none")
  s["marker_frames"] = marker_frames;
  s["journal_toon_frames"] = journal_toon;  // held by the journal, written or not
  s["journal_marker_frames"] = journal_markers;
  s["video"] = options.video;
  s["bad_records"] = bad_poses + bad_toon;
  s["recovered"] = !rr.clean_end;
  s["journal"] = {{"records", rr.records},
                  {"valid_bytes", rr.valid_bytes},
                  {"file_bytes", rr.file_bytes},
                  {"tail", rr.tail_problem}};
  if (!end_stats.is_discarded() && !end_stats.is_null()) s["stats"] = end_stats;
  s["meta"] = header.value("meta", nlohmann::json::object());
  s["started_utc"] = header.value("started_utc", "");
  s["finalised_utc"] = utc_stamp("%Y-%m-%dT%H:%M:%SZ");
  s["toonstage_version"] = kVersion;
  if (marker_frames > 0) s["files"]["markers"] = "markers.c3d";
  if (Status st = write_text_file(take_dir / "take.json", s.dump(2) + "\n"); !st) return st;
  std::filesystem::remove(journal, ec);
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
  if (s.value("recovered", false)) out += "; recovered from an unfinished journal";
  return out;
}

Recorder::Recorder(RecorderOptions options) : options_(std::move(options)) {}

Recorder::~Recorder() {
  if (recording_) (void)stop(nullptr);
}

Status Recorder::start(const std::string& name, const TakeSetup& setup, nlohmann::json* info) {
  std::lock_guard lock(mutex_);
  if (recording_) return {Status::Code::kBusy, "take '" + take_name_ + "' is already recording"};
  if (thread_.joinable()) thread_.join();  // a take that expired by itself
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
  if (Status s = journal_.open(dir / kJournalFile); !s) return s;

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
  if (Status s = journal_.append(RecordType::kHeader, h.dump()); !s) return s;
  if (Status s = journal_.sync(); !s) return s;

  take_dir_ = dir;
  take_name_ = take;
  started_ns_ = stage::monotonic_now_ns();
  poses_ = marker_frames_ = toon_frames_ = write_errors_ = 0;
  expired_ = false;
  last_error_.clear();
  queue_ = std::make_shared<BoundedQueue<RecordItemPtr>>(options_.queue_frames);
  thread_ = std::thread([this, q = queue_] { run(q); });
  recording_ = true;
  log::get("recorder")->info("take '{}' started in {}", take, dir.string());
  if (info) *info = {{"take", take}, {"path", dir.string()}};
  return Status::ok();
}

void Recorder::run(std::shared_ptr<BoundedQueue<RecordItemPtr>> queue) {
  using namespace std::chrono;
  auto last_sync = steady_clock::now();
  const auto flush = milliseconds(options_.flush_interval_ms);
  while (true) {
    auto item = queue->pop(milliseconds(50));
    if (item && *item) {
      const Status s = journal_.append((*item)->type, encode(**item));
      if (!s) {
        if (write_errors_++ == 0) {
          std::lock_guard lock(mutex_);
          last_error_ = s.message();
          log::get("recorder")->error("{}", s.message());
        }
      } else {
        switch ((*item)->type) {
          case RecordType::kPose: ++poses_; break;
          case RecordType::kMarkers: ++marker_frames_; break;
          case RecordType::kToon: ++toon_frames_; break;
          default: break;
        }
      }
    } else if (queue->closed()) {
      break;  // closed and drained
    }
    if (steady_clock::now() - last_sync >= flush) {
      (void)journal_.sync();
      last_sync = steady_clock::now();
    }
    const double elapsed = static_cast<double>(stage::monotonic_now_ns() - started_ns_) * 1e-9;
    if (elapsed > options_.max_seconds && !expired_) {
      expired_ = true;
      queue->close();  // refuse new items; drain what is queued, then stop
    }
  }
}

void Recorder::submit(RecordItemPtr item) {
  if (!recording_) return;
  std::shared_ptr<BoundedQueue<RecordItemPtr>> q;
  {
    std::lock_guard lock(mutex_);
    q = queue_;
  }
  if (q) q->push(std::move(item));
}

void Recorder::poll() {
  if (recording_ && (expired_ || write_errors_ > 0)) {
    log::get("recorder")
        ->warn("take '{}' stops: {}", take_name_,
               expired_ ? "recorder.max_seconds reached" : "write errors");
    (void)stop(nullptr);
  }
}

Status Recorder::stop(nlohmann::json* summary) {
  std::shared_ptr<BoundedQueue<RecordItemPtr>> q;
  {
    std::lock_guard lock(mutex_);
    if (!recording_) return {Status::Code::kNotFound, "no take is recording"};
    recording_ = false;
    q = queue_;
  }
  q->close();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(mutex_);
  const auto counters = q->counters();
  nlohmann::json stats{
      {"poses", poses_.load()},
      {"marker_frames", marker_frames_.load()},
      {"toon_frames", toon_frames_.load()},
      {"queue_dropped", counters.dropped},
      {"write_errors", write_errors_.load()},
      {"seconds", static_cast<double>(stage::monotonic_now_ns() - started_ns_) * 1e-9}};
  (void)journal_.append(RecordType::kEnd, stats.dump());
  Status closed = journal_.close();
  queue_.reset();
  nlohmann::json s;
  Status st = finalise_take(take_dir_, options_.finalise, &s);
  if (!st) {
    log::get("recorder")->error("take '{}': {}", take_name_, st.message());
    return st;
  }
  s["path"] = take_dir_.string();
  last_summary_ = s;
  if (summary) *summary = s;
  return closed;
}

nlohmann::json Recorder::status() const {
  std::lock_guard lock(mutex_);
  nlohmann::json j{
      {"recording", recording_.load()},       {"directory", options_.directory.string()},
      {"take", recording_ ? take_name_ : ""}, {"frames", poses_.load()},
      {"toon_frames", toon_frames_.load()},   {"write_errors", write_errors_.load()}};
  if (queue_) j["queue_dropped"] = queue_->counters().dropped;
  if (!last_error_.empty()) j["last_error"] = last_error_;
  if (!last_summary_.is_null()) j["last_take"] = last_summary_.value("take", "");
  return j;
}

nlohmann::json Recorder::list() const {
  nlohmann::json out = nlohmann::json::array();
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(options_.directory, ec)) {
    if (!e.is_directory()) continue;
    nlohmann::json t{{"name", e.path().filename().string()}};
    if (std::filesystem::exists(e.path() / "take.json")) {
      t["state"] = "finished";
      std::ifstream in(e.path() / "take.json");
      auto j = nlohmann::json::parse(in, nullptr, false);
      if (!j.is_discarded()) {
        t["frames"] = j.value("frames", 0);
        t["duration_s"] = j.value("duration_s", 0.0);
      }
    } else if (std::filesystem::exists(e.path() / kJournalFile)) {
      t["state"] = (recording_ && e.path() == take_dir_) ? "recording" : "unfinished";
    } else {
      continue;
    }
    out.push_back(std::move(t));
  }
  return out;
}

}  // namespace toonstage::host
