#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <thread>

#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"
#include "firmware-host/daemon/journal.hpp"
#include "firmware-host/daemon/recorder.hpp"
#include "tests/support/test_data.hpp"

using namespace toonstage;
using namespace toonstage::host;

namespace {

motion::Skeleton two_bones() {
  using motion::Channel;
  motion::Skeleton s;
  const int root = s.add_joint("Hips", -1, Eigen::Vector3d::Zero(),
                               {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                                Channel::kZrotation, Channel::kXrotation, Channel::kYrotation});
  const int spine = s.add_joint("Spine", root, Eigen::Vector3d(0, 0.2, 0),
                                {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation});
  s.add_joint("Head", spine, Eigen::Vector3d(0, 0.3, 0), {}, true);
  return s;
}

TakeSetup setup() {
  TakeSetup t;
  t.skeleton = motion::stretchable_skeleton(two_bones());
  t.frame_time = 1.0 / 120.0;
  t.video_fps = 30;
  t.meta = {{"test", true}};
  return t;
}

RecordItemPtr pose(std::uint64_t i, int channels) {
  auto r = std::make_shared<RecordItem>();
  r->type = RecordType::kPose;
  r->index = i;
  r->capture_ns = static_cast<stage::Nanos>(i) * 8333333;
  r->channels.assign(static_cast<std::size_t>(channels), 0.0);
  r->channels[0] = 0.01 * static_cast<double>(i);
  return r;
}

RecordItemPtr toon(std::uint64_t i) {
  cv::Mat img(48, 64, CV_8UC3, cv::Scalar(200, 80, 20));
  std::vector<unsigned char> buf;
  cv::imencode(".jpg", img, buf);
  auto r = std::make_shared<RecordItem>();
  r->type = RecordType::kToon;
  r->index = i;
  r->jpeg = std::make_shared<const std::string>(buf.begin(), buf.end());
  return r;
}

}  // namespace

TEST(Journal, TornTailAndCorruptionStopTheReader) {
  test::TempDir dir;
  const auto f = dir.path() / "j.tsj";
  {
    JournalWriter w;
    ASSERT_TRUE(w.open(f));
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(w.append(RecordType::kPose, std::string(100, 'a' + i)));
    ASSERT_TRUE(w.close());
    JournalWriter again;
    EXPECT_FALSE(again.open(f)) << "a journal is never overwritten";
  }
  const auto full = std::filesystem::file_size(f);
  int n = 0;
  auto r = read_journal(f, [&](RecordType, std::string_view p) {
    EXPECT_EQ(p.size(), 100u);
    ++n;
  });
  EXPECT_EQ(n, 5);
  EXPECT_TRUE(r.tail_problem.empty());
  // Cut in the middle of the last record: four survive.
  std::filesystem::resize_file(f, full - 50);
  n = 0;
  r = read_journal(f, [&](RecordType, std::string_view) { ++n; });
  EXPECT_EQ(n, 4);
  EXPECT_NE(r.tail_problem.find("runs past the end"), std::string::npos) << r.tail_problem;
  // Flip a payload byte of record 3: two survive, the CRC says why.
  {
    std::fstream io(f, std::ios::in | std::ios::out | std::ios::binary);
    io.seekp(8 + 2 * 116 + 16 + 10);
    io.put('Z');
  }
  // Record 3 fails its CRC: the reader resynchronises on record 4 (the old reader stopped
  // there and dropped it); the intact prefix still ends before record 3.
  n = 0;
  r = read_journal(f, [&](RecordType, std::string_view) { ++n; });
  EXPECT_EQ(n, 3);
  EXPECT_NE(r.tail_problem.find("CRC"), std::string::npos);
  EXPECT_EQ(r.valid_bytes, 8u + 2 * 116);
  EXPECT_EQ(r.end_bytes, 8u + 4 * 116);
  EXPECT_EQ(r.resyncs, 1u);
  EXPECT_EQ(r.skipped_bytes, 116u + (full - 50 - (8 + 4 * 116)));
}

TEST(Journal, NotAJournalIsAParseErrorWithOffset) {
  test::TempDir dir;
  const auto f = dir.path() / "x";
  std::ofstream(f) << "hello world, not a journal";
  EXPECT_THROW(read_journal(f, [](RecordType, std::string_view) {}), ParseError);
}

TEST(Recorder, TakeBecomesBvhVideoAndSidecar) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  o.flush_interval_ms = 10;
  Recorder rec(o);
  const TakeSetup ts = setup();
  nlohmann::json info;
  ASSERT_TRUE(rec.start("t1", ts, &info));
  EXPECT_EQ(rec.start("t2", ts, &info).code(), Status::Code::kBusy);
  const int ch = ts.skeleton.channel_count();
  for (std::uint64_t i = 0; i < 40; ++i) {
    rec.submit(pose(i, ch));
    if (i % 4 == 0) rec.submit(toon(i));
  }
  nlohmann::json summary;
  ASSERT_TRUE(rec.stop(&summary)) << summary.dump();
  EXPECT_EQ(summary["state"], "finishing");
  ASSERT_TRUE(rec.wait_finished(&summary)) << summary.dump();
  EXPECT_EQ(summary["frames"], 40);
  EXPECT_EQ(summary["toon_frames"], 10);  // 40 frames at 120 Hz: 10 video frames at 30 fps
  EXPECT_FALSE(summary["recovered"].get<bool>());
  const auto take = dir.path() / "t1";
  const auto clip = motion::read_bvh(take / "take.bvh");
  EXPECT_EQ(clip.frame_count(), 40);
  EXPECT_NEAR(clip.channels(39, 0), 0.39, 1e-12);
  EXPECT_TRUE(std::filesystem::exists(take / "take.json"));
  EXPECT_FALSE(std::filesystem::exists(take / kJournalFile));
  cv::VideoCapture cap((take / "toon.avi").string());
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)), 10);
  EXPECT_EQ(rec.stop(&summary).code(), Status::Code::kNotFound);
  EXPECT_EQ(rec.start("t1", ts, &info).code(), Status::Code::kBusy) << "the folder exists";
  EXPECT_EQ(rec.start("../evil", ts, &info).code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(rec.list().size(), 1u);
}

TEST(Recorder, UnfinishedJournalIsRecovered) {
  test::TempDir dir;
  const TakeSetup ts = setup();
  const int ch = ts.skeleton.channel_count();
  // What a SIGKILLed daemon leaves: a journal with no End record and a torn last record.
  const auto take = dir.path() / "crashed";
  {
    RecorderOptions o;
    o.directory = dir.path();
    Recorder rec(o);
    ASSERT_TRUE(rec.start("crashed", ts, nullptr));
    for (std::uint64_t i = 0; i < 25; ++i) rec.submit(pose(i, ch));
    // Let the recorder thread write, then copy the journal as it is at this instant.
    for (int i = 0; i < 200 && rec.status()["frames"].get<int>() < 25; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::filesystem::copy_file(take / kJournalFile, dir.path() / "snapshot.tsj");
    ASSERT_TRUE(rec.stop(nullptr));
    ASSERT_TRUE(rec.wait_finished());
  }
  std::filesystem::remove_all(take);
  std::filesystem::create_directories(take);
  std::filesystem::copy_file(dir.path() / "snapshot.tsj", take / kJournalFile);
  std::filesystem::resize_file(take / kJournalFile,
                               std::filesystem::file_size(take / kJournalFile) - 7);
  nlohmann::json summary;
  ASSERT_TRUE(finalise_take(take, {}, &summary)) << summary.dump();
  EXPECT_TRUE(summary["recovered"].get<bool>());
  EXPECT_EQ(summary["frames"], 24);
  EXPECT_EQ(motion::read_bvh(take / "take.bvh").frame_count(), 24);
  // The intact records end before the end of the file (the torn record): the journal is kept,
  // and finishing it again gives the same take.
  EXPECT_TRUE(summary["journal"]["kept"].get<bool>());
  ASSERT_TRUE(std::filesystem::exists(take / kJournalFile));
  ASSERT_TRUE(finalise_take(take, {}, &summary));
  EXPECT_EQ(summary["frames"], 24);
}

// `toonstage recover --video none` said "0 toon frames" of a journal that held 75: the summary
// says what the journal held and what was written.
TEST(Recorder, FinaliseReportsWhatTheJournalHeldAndWhatWasWritten) {
  test::TempDir dir;
  const TakeSetup ts = setup();
  const int ch = ts.skeleton.channel_count();
  const auto take = dir.path() / "t";
  {
    RecorderOptions o;
    o.directory = dir.path();
    Recorder rec(o);
    ASSERT_TRUE(rec.start("t", ts, nullptr));
    for (std::uint64_t i = 0; i < 75; ++i) {
      rec.submit(pose(i, ch));
      rec.submit(toon(i));
    }
    for (int i = 0; i < 400 && rec.status()["toon_frames"].get<int>() < 75; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::filesystem::copy_file(take / kJournalFile, dir.path() / "snapshot.tsj");
    ASSERT_TRUE(rec.stop(nullptr));
    ASSERT_TRUE(rec.wait_finished());
  }
  std::filesystem::remove_all(take);
  std::filesystem::create_directories(take);
  std::filesystem::copy_file(dir.path() / "snapshot.tsj", take / kJournalFile);
  FinaliseOptions none;
  none.video = "none";
  nlohmann::json summary;
  ASSERT_TRUE(finalise_take(take, none, &summary)) << summary.dump();
  EXPECT_EQ(summary["toon_frames"], 0);
  EXPECT_EQ(summary["journal_toon_frames"], 75);
  const std::string line = describe_finalised(summary);
  EXPECT_NE(line.find("toon frames: 75 in the journal, 0 written (video none)"), std::string::npos)
      << line;
  EXPECT_NE(line.find("75 frames"), std::string::npos) << line;
}

namespace {

// A noisy toon frame: JPEGs of ~`kb` kB that do not compress away.
std::shared_ptr<const std::string> noisy_jpeg(int w, int h, unsigned seed) {
  cv::Mat img(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(img, cv::RNG::UNIFORM, 0, 255);
  std::vector<unsigned char> buf;
  cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
  return std::make_shared<const std::string>(buf.begin(), buf.end());
}

RecordItemPtr toon_at(std::uint64_t i, stage::Nanos capture,
                      std::shared_ptr<const std::string> jpeg) {
  auto r = std::make_shared<RecordItem>();
  r->type = RecordType::kToon;
  r->index = i;
  r->capture_ns = capture;
  r->jpeg = std::move(jpeg);
  return r;
}

bool wait_for(const std::function<bool()>& done, int ms = 5000) {
  for (int i = 0; i < ms / 5; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return done();
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

// Issue 16 item 4: stop() finished the take on the caller's thread under the recorder's mutex,
// re-encoding every JPEG (status() blocked meanwhile). It now returns at once; a finisher
// thread writes the files while status() says `finishing` with its progress.
TEST(Recorder, StopReturnsAtOnceAndTheTakeFinishesInTheBackground) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  o.queue_frames = 100000;
  Recorder rec(o);
  const TakeSetup ts = setup();
  const int ch = ts.skeleton.channel_count();
  ASSERT_TRUE(rec.start("long", ts, nullptr));
  const auto jpeg = noisy_jpeg(640, 360, 1);
  const int seconds = 20;  // 2400 poses, 600 toon frames of ~150 kB
  for (std::uint64_t i = 0; i < 120u * seconds; ++i) {
    auto p = std::const_pointer_cast<RecordItem>(pose(i, ch));
    rec.submit(p);
    if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpeg));
  }
  ASSERT_TRUE(
      wait_for([&] { return rec.status()["toon_frames"].get<int>() == 30 * seconds; }, 30000));
  auto t0 = std::chrono::steady_clock::now();
  nlohmann::json summary;
  ASSERT_TRUE(rec.stop(&summary));
  const double stop_ms = ms_since(t0);
  EXPECT_LT(stop_ms, 100.0) << "stop() must not finish the take itself";
  EXPECT_EQ(summary["state"], "finishing");
  t0 = std::chrono::steady_clock::now();
  const auto st = rec.status();
  EXPECT_LT(ms_since(t0), 50.0) << "status() must not wait for the finish";
  EXPECT_EQ(rec.list().at(0)["state"], "finishing");
  EXPECT_EQ(st["state"], "finishing") << st.dump();
  ASSERT_EQ(st["finishing"].size(), 1u) << st.dump();
  EXPECT_GE(st["finishing"][0]["progress"].get<double>(), 0.0);
  t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(rec.wait_finished(&summary)) << summary.dump();
  std::printf("stop() %.2f ms; the finisher wrote a %d s take in %.0f ms\n", stop_ms, seconds,
              ms_since(t0));
  EXPECT_EQ(summary["frames"], 120 * seconds);
  EXPECT_EQ(summary["toon_frames"], 30 * seconds);
  EXPECT_EQ(rec.status()["state"], "idle");
  EXPECT_EQ(rec.list().at(0)["state"], "finished");
}

// The video holds the JPEG bytes as they are (OpenCV's VideoWriter decoded and re-encoded each
// one): read back by OpenCV's own AVI demuxer, every frame decodes to exactly what the toon
// JPEG decodes to; ffprobe, when installed, agrees on the codec, size and frame count.
TEST(Recorder, TheVideoIsTheToonJpegsAsTheyAre) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  Recorder rec(o);
  const TakeSetup ts = setup();
  const int ch = ts.skeleton.channel_count();
  ASSERT_TRUE(rec.start("v", ts, nullptr));
  std::vector<std::shared_ptr<const std::string>> jpegs;
  for (unsigned k = 0; k < 8; ++k) jpegs.push_back(noisy_jpeg(320, 180, k + 10));
  for (std::uint64_t i = 0; i < 32; ++i) {
    auto p = std::const_pointer_cast<RecordItem>(pose(i, ch));
    rec.submit(p);
    if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpegs[i / 4]));
  }
  ASSERT_TRUE(rec.stop(nullptr));
  nlohmann::json summary;
  ASSERT_TRUE(rec.wait_finished(&summary)) << summary.dump();
  const auto avi = dir.path() / "v" / "toon.avi";
  cv::VideoCapture cap(avi.string(), cv::CAP_OPENCV_MJPEG);
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)), 8);
  EXPECT_NEAR(cap.get(cv::CAP_PROP_FPS), 30.0, 1e-6);
  for (int k = 0; k < 8; ++k) {
    cv::Mat got;
    ASSERT_TRUE(cap.read(got)) << k;
    const auto& b = *jpegs[static_cast<std::size_t>(k)];
    const cv::Mat want =
        cv::imdecode(std::vector<unsigned char>(b.begin(), b.end()), cv::IMREAD_COLOR);
    ASSERT_EQ(got.size(), want.size());
    EXPECT_EQ(cv::norm(got, want, cv::NORM_INF), 0.0) << "frame " << k << " was re-encoded";
  }
  if (std::system("command -v ffprobe >/dev/null 2>&1") == 0) {
    const auto out = dir.path() / "probe.txt";
    const std::string cmd =
        "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
        "stream=codec_name,width,height,nb_read_frames -of csv=p=0 " +
        avi.string() + " > " + out.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream in(out);
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "mjpeg,320,180,8");
  } else {
    std::printf("ffprobe is not installed: only OpenCV's reader checked the AVI\n");
  }
}

// Issue 16 item 6: a gap in the source's frame indices (a queue drop, a lost packet) shortened
// the BVH against the video and the C3D. Now each source frame index has a BVH frame (a gap
// holds the last pose, take.json says where), the C3D has one frame per BVH frame (occluded in
// a gap), and the video follows capture time (a held picture in a gap).
TEST(Recorder, AGapInTheSourceIsHeldSoTheBvhC3dAndVideoStayAligned) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  Recorder rec(o);
  TakeSetup ts = setup();
  ts.marker_labels = {"a", "b"};
  const int ch = ts.skeleton.channel_count();
  ASSERT_TRUE(rec.start("gap", ts, nullptr));
  const auto jpeg = noisy_jpeg(64, 48, 3);
  std::uint64_t submitted = 0;
  for (std::uint64_t i = 0; i < 120; ++i) {
    if (i >= 40 && i < 64) continue;  // 24 frames (0.2 s) lost
    auto p = std::const_pointer_cast<RecordItem>(pose(i, ch));
    rec.submit(p);
    auto mf = std::make_shared<stage::MarkerFrame>();
    mf->markers.resize(2);
    for (std::uint32_t k = 0; k < 2; ++k) {
      mf->markers[k].id = k;
      mf->markers[k].position = Eigen::Vector3f(0.1f * static_cast<float>(i), 0, 0);
      mf->markers[k].residual = 0.5f;
    }
    auto m = std::make_shared<RecordItem>();
    m->type = RecordType::kMarkers;
    m->index = i;
    m->capture_ns = p->capture_ns;
    m->markers = mf;
    rec.submit(m);
    if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpeg));
    ++submitted;
  }
  ASSERT_TRUE(rec.stop(nullptr));
  nlohmann::json s;
  ASSERT_TRUE(rec.wait_finished(&s)) << s.dump();
  const auto take = dir.path() / "gap";
  const auto clip = motion::read_bvh(take / "take.bvh");
  ASSERT_EQ(clip.frame_count(), 120) << "one BVH frame per source frame index";
  for (int f = 40; f < 64; ++f) EXPECT_EQ(clip.channels(f, 0), clip.channels(39, 0)) << f;
  EXPECT_NEAR(clip.channels(64, 0), 0.64, 1e-12);
  const auto meta = nlohmann::json::parse(std::ifstream(take / "take.json"));
  EXPECT_EQ(meta["timeline"]["filled_frames"], 24);
  ASSERT_EQ(meta["timeline"]["gaps"].size(), 1u);
  EXPECT_EQ(meta["timeline"]["gaps"][0]["frame"], 40);
  EXPECT_EQ(meta["timeline"]["gaps"][0]["frames"], 24);
  const auto c3d = motion::read_c3d(take / "markers.c3d");
  EXPECT_EQ(c3d.frame_count(), clip.frame_count());
  EXPECT_EQ(meta["marker_frames"], 120) << "what the C3D holds";
  EXPECT_EQ(meta["timeline"]["marker_filled_frames"], 24);
  EXPECT_EQ(meta["journal_marker_frames"], 96);
  cv::VideoCapture cap((take / "toon.avi").string(), cv::CAP_OPENCV_MJPEG);
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)), 30) << "1 s at 30 fps";
  EXPECT_EQ(meta["timeline"]["video_held_frames"], 6);
  (void)submitted;
}

// Issue 16 item 7: `toonstage recover` on a live take finished it from under the daemon.
TEST(Recorder, ALiveTakeIsNotFinishedByRecover) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  Recorder rec(o);
  const TakeSetup ts = setup();
  ASSERT_TRUE(rec.start("live", ts, nullptr));
  for (std::uint64_t i = 0; i < 10; ++i) rec.submit(pose(i, ts.skeleton.channel_count()));
  nlohmann::json s;
  const Status st = finalise_take(dir.path() / "live", {}, &s);
  EXPECT_EQ(st.code(), Status::Code::kBusy) << st.message();
  EXPECT_NE(st.message().find("live"), std::string::npos) << st.message();
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "live" / "take.bvh"));
  ASSERT_TRUE(rec.stop(nullptr));
  ASSERT_TRUE(rec.wait_finished(&s)) << s.dump();
  EXPECT_EQ(s["frames"], 10);
}

// A damaged record in the middle (a bad sector) used to end the take there; the finaliser now
// resynchronises past it, the lost pose is held, and the journal is kept.
TEST(Recorder, ADamagedRecordCostsOneFrameNotTheRestOfTheTake) {
  test::TempDir dir;
  const TakeSetup ts = setup();
  const int ch = ts.skeleton.channel_count();
  const auto take = dir.path() / "bad";
  {
    RecorderOptions o;
    o.directory = dir.path();
    Recorder rec(o);
    ASSERT_TRUE(rec.start("bad", ts, nullptr));
    for (std::uint64_t i = 0; i < 50; ++i) rec.submit(pose(i, ch));
    ASSERT_TRUE(wait_for([&] { return rec.status()["frames"].get<int>() == 50; }));
    rec.shutdown();  // SIGTERM: the journal is closed, not finished
  }
  ASSERT_TRUE(std::filesystem::exists(take / kJournalFile));
  // Flip a byte in the 21st pose record's payload.
  std::uint64_t header_bytes = 0;
  std::uint64_t record_bytes = 0;
  {
    std::uint64_t pos = 8;
    int k = 0;
    (void)read_journal(take / kJournalFile, [&](RecordType t, std::string_view p) {
      if (t == RecordType::kHeader) header_bytes = 16 + p.size();
      if (t == RecordType::kPose && record_bytes == 0) record_bytes = 16 + p.size();
      pos += 16 + p.size();
      ++k;
    });
    ASSERT_GT(record_bytes, 0u);
  }
  {
    std::fstream io(take / kJournalFile, std::ios::in | std::ios::out | std::ios::binary);
    io.seekp(static_cast<std::streamoff>(8 + header_bytes + 20 * record_bytes + 30));
    io.put('\x7f');
  }
  nlohmann::json s;
  ASSERT_TRUE(finalise_take(take, {}, &s)) << s.dump();
  EXPECT_EQ(s["frames"], 50) << "the lost pose is held, the other 29 after it are kept";
  EXPECT_EQ(s["timeline"]["filled_frames"], 1);
  EXPECT_EQ(s["journal"]["resyncs"], 1);
  EXPECT_TRUE(s["journal"]["kept"].get<bool>());
  EXPECT_TRUE(std::filesystem::exists(take / kJournalFile));
  EXPECT_TRUE(s["recovered"].get<bool>());
}

// SIGTERM: shutdown() closes the journal (with its End record) in well under a second, however
// long the take, and `toonstage recover` (finalise_take) finishes it as a clean take.
TEST(Recorder, ShutdownClosesTheJournalForRecover) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  Recorder rec(o);
  const TakeSetup ts = setup();
  ASSERT_TRUE(rec.start("term", ts, nullptr));
  const auto jpeg = noisy_jpeg(640, 360, 4);
  for (std::uint64_t i = 0; i < 400; ++i) {
    auto p = std::const_pointer_cast<RecordItem>(pose(i, ts.skeleton.channel_count()));
    rec.submit(p);
    if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpeg));
  }
  const auto t0 = std::chrono::steady_clock::now();
  rec.shutdown();
  EXPECT_LT(ms_since(t0), 1000.0);
  EXPECT_FALSE(rec.recording());
  const auto take = dir.path() / "term";
  ASSERT_TRUE(std::filesystem::exists(take / kJournalFile));
  EXPECT_FALSE(std::filesystem::exists(take / "take.bvh"));
  nlohmann::json s;
  ASSERT_TRUE(finalise_take(take, {}, &s)) << s.dump();
  EXPECT_FALSE(s["recovered"].get<bool>()) << "the End record is there";
  EXPECT_FALSE(std::filesystem::exists(take / kJournalFile));
}

// Issue 16 item 7: stop() from two threads both joined the recorder thread (std::system_error
// or a crash); one stops the take, the other is told nothing is recording.
TEST(Recorder, ConcurrentStopsStopOnce) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  Recorder rec(o);
  const TakeSetup ts = setup();
  for (int round = 0; round < 20; ++round) {
    char name[16];
    std::snprintf(name, sizeof name, "r%02d", round);
    ASSERT_TRUE(rec.start(name, ts, nullptr));
    rec.submit(pose(0, ts.skeleton.channel_count()));
    std::atomic<int> ok{0}, not_found{0};
    auto stopper = [&] {
      const Status s = rec.stop(nullptr);
      (s ? ok : not_found)++;
      (void)rec.list();
      rec.poll();
    };
    std::thread a(stopper), b(stopper);
    a.join();
    b.join();
    EXPECT_EQ(ok.load(), 1);
    EXPECT_EQ(not_found.load(), 1);
  }
  ASSERT_TRUE(rec.wait_finished());
  EXPECT_EQ(rec.list().size(), 20u);
}

// Issue 16 item 5: a full disk. The take stops with a clear error, its journal is kept and no
// take.json claims a finished take; a finish that fails for space removes its .part files and
// keeps the journal. Needs root (a 3 MB tmpfs).
TEST(Recorder, AFullDiskStopsTheTakeWithAClearErrorAndKeepsTheJournal) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to mount a small tmpfs";
  test::TempDir dir;
  const auto mnt = dir.path() / "small";
  std::filesystem::create_directories(mnt);
  if (std::system(("mount -t tmpfs -o size=3m tmpfs " + mnt.string()).c_str()) != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here";
  struct Unmount {
    std::filesystem::path p;
    ~Unmount() { (void)std::system(("umount " + p.string()).c_str()); }
  } unmount{mnt};
  const TakeSetup ts = setup();
  const int ch = ts.skeleton.channel_count();
  const auto jpeg = noisy_jpeg(640, 360, 5);  // ~150 kB: 3 MB hold ~20
  {
    RecorderOptions o;
    o.directory = mnt;
    Recorder rec(o);
    ASSERT_TRUE(rec.start("full", ts, nullptr));
    for (std::uint64_t i = 0; i < 200; ++i) {
      auto p = std::const_pointer_cast<RecordItem>(pose(i, ch));
      rec.submit(p);
      if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpeg));
    }
    ASSERT_TRUE(wait_for([&] { return rec.status()["write_errors"].get<int>() > 0; }));
    rec.poll();
    EXPECT_FALSE(rec.recording()) << "a failed write stops the take";
    const Status fin = rec.wait_finished();
    EXPECT_FALSE(fin) << "the take's files cannot fit";
    const auto st = rec.status();
    ASSERT_TRUE(st.contains("last_error")) << st.dump();
    const std::string err = st["last_error"].get<std::string>();
    EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
    EXPECT_TRUE(std::filesystem::exists(mnt / "full" / kJournalFile));
    EXPECT_FALSE(std::filesystem::exists(mnt / "full" / "take.json"));
    EXPECT_FALSE(std::filesystem::exists(mnt / "full" / "take.bvh.part"));
    EXPECT_FALSE(std::filesystem::exists(mnt / "full" / "toon.part.avi"));
    // Start another take: the recorder still works (and fails cleanly for space again).
    nlohmann::json info;
    const Status again = rec.start("next", ts, &info);
    if (again) {
      ASSERT_TRUE(rec.stop(nullptr));
      (void)rec.wait_finished();
    }
  }
  // A journal that fits, whose finish does not: 1.6 MB of toon frames, then the AVI needs
  // another 1.6 MB of a 3 MB disk.
  std::filesystem::remove_all(mnt / "full");
  std::filesystem::remove_all(mnt / "next");
  {
    RecorderOptions o;
    o.directory = mnt;
    Recorder rec(o);
    ASSERT_TRUE(rec.start("tight", ts, nullptr));
    for (std::uint64_t i = 0; i < 40; ++i) {
      auto p = std::const_pointer_cast<RecordItem>(pose(i, ch));
      rec.submit(p);
      if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpeg));
    }
    ASSERT_TRUE(wait_for([&] { return rec.status()["toon_frames"].get<int>() == 10; }));
    EXPECT_EQ(rec.status()["write_errors"], 0);
    ASSERT_TRUE(rec.stop(nullptr));
    const Status fin = rec.wait_finished();
    ASSERT_FALSE(fin);
    EXPECT_NE(fin.message().find("No space left on device"), std::string::npos) << fin.message();
    EXPECT_NE(fin.message().find("journal is kept"), std::string::npos) << fin.message();
  }
  EXPECT_TRUE(std::filesystem::exists(mnt / "tight" / kJournalFile));
  EXPECT_FALSE(std::filesystem::exists(mnt / "tight" / "take.json"));
  EXPECT_FALSE(std::filesystem::exists(mnt / "tight" / "toon.part.avi"));
  // With room again, recover finishes it.
  std::filesystem::copy_file(mnt / "tight" / kJournalFile, dir.path() / "j.tsj");
  std::filesystem::remove_all(mnt / "tight");
  std::filesystem::create_directories(dir.path() / "tight");
  std::filesystem::copy_file(dir.path() / "j.tsj", dir.path() / "tight" / kJournalFile);
  nlohmann::json s;
  ASSERT_TRUE(finalise_take(dir.path() / "tight", {}, &s)) << s.dump();
  EXPECT_EQ(s["toon_frames"], 10);
}

// SIGTERM while a take finishes: the finish stops at the next record, its .part files go, the
// journal stays and `toonstage recover` finishes it later.
TEST(Recorder, ShutdownInterruptsAFinishAndKeepsTheJournal) {
  test::TempDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  o.queue_frames = 100000;
  o.finalise.video = "png";  // the slow writer: a PNG encode per frame
  Recorder rec(o);
  const TakeSetup ts = setup();
  ASSERT_TRUE(rec.start("cut", ts, nullptr));
  const auto jpeg = noisy_jpeg(640, 360, 6);
  for (std::uint64_t i = 0; i < 2400; ++i) {
    auto p = std::const_pointer_cast<RecordItem>(pose(i, ts.skeleton.channel_count()));
    rec.submit(p);
    if (i % 4 == 0) rec.submit(toon_at(i, p->capture_ns, jpeg));
  }
  ASSERT_TRUE(wait_for([&] { return rec.status()["toon_frames"].get<int>() == 600; }, 30000));
  ASSERT_TRUE(rec.stop(nullptr));
  ASSERT_TRUE(wait_for([&] {
    const auto st = rec.status();
    return !st["finishing"].empty() && st["finishing"][0]["progress"].get<double>() > 0.05;
  }));
  const auto t0 = std::chrono::steady_clock::now();
  rec.shutdown();
  EXPECT_LT(ms_since(t0), 1000.0);
  const auto take = dir.path() / "cut";
  EXPECT_TRUE(std::filesystem::exists(take / kJournalFile));
  EXPECT_FALSE(std::filesystem::exists(take / "take.json"));
  EXPECT_FALSE(std::filesystem::exists(take / "take.bvh.part"));
  EXPECT_FALSE(std::filesystem::exists(take / "toon.part"));
  nlohmann::json s;
  ASSERT_TRUE(finalise_take(take, {}, &s)) << s.dump();
  EXPECT_EQ(s["frames"], 2400);
  EXPECT_FALSE(s["recovered"].get<bool>());
}
