#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <fstream>
#include <thread>

#include "core/motion/bvh.hpp"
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
  n = 0;
  r = read_journal(f, [&](RecordType, std::string_view) { ++n; });
  EXPECT_EQ(n, 2);
  EXPECT_NE(r.tail_problem.find("CRC"), std::string::npos);
  EXPECT_EQ(r.valid_bytes, 8u + 2 * 116);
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
  EXPECT_EQ(summary["frames"], 40);
  EXPECT_EQ(summary["toon_frames"], 10);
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
  EXPECT_EQ(finalise_take(take, {}, &summary).code(), Status::Code::kNotFound);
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
