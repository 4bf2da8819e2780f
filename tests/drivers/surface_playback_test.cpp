#include "drivers/surfaces/surface_playback.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <mutex>
#include <thread>
#include <vector>

#include "core/surface/cage.hpp"
#include "core/surface/mesh_io.hpp"
#include "tests/support/test_data.hpp"

using namespace toonstage;
using namespace toonstage::drivers;
using namespace std::chrono_literals;

namespace {

// A closed box mesh (the cage maker's), squashed a little more every frame.
void write_sequence(const std::filesystem::path& dir, int frames, double rate) {
  Eigen::MatrixXd pts(2, 3);
  pts << -0.5, 0.0, -0.3, 0.5, 1.8, 0.3;
  const surface::TriMesh box = surface::make_box_cage(pts, 0.0, {2, 4, 2});
  surface::MeshSequenceWriter w(dir, ".ply");
  for (int t = 0; t < frames; ++t) {
    surface::TriMesh m = box;
    m.V.col(1) *= 1.0 - 0.01 * t;
    w.write(m);
  }
  if (rate > 0) std::ofstream(dir / "sequence.json") << "{\"rate_hz\": " << rate << "}\n";
}

struct Frames {
  std::mutex m;
  std::vector<std::shared_ptr<const SurfaceFrame>> got;
  SurfaceCallback callback() {
    return [this](std::shared_ptr<const SurfaceFrame> f) {
      std::lock_guard lock(m);
      got.push_back(std::move(f));
    };
  }
};

bool wait_for(const std::function<bool()>& pred) {
  for (int i = 0; i < 500 && !pred(); ++i) std::this_thread::sleep_for(10ms);
  return pred();
}

}  // namespace

TEST(SurfacePlayback, PlaysTheFolderAtItsRateOnce) {
  test::TempDir dir("surface-seq");
  write_sequence(dir.path(), 12, 30.0);
  SurfacePlaybackOptions o;
  o.folder = dir.path();
  o.realtime = false;
  o.loop = false;
  SurfacePlayback src(o);
  ASSERT_TRUE(src.open()) << src.health().last_error;
  EXPECT_DOUBLE_EQ(src.rate_hz(), 30.0);
  EXPECT_EQ(src.frame_count(), 12);
  EXPECT_GT(src.faces().rows(), 0);
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback()));
  ASSERT_TRUE(wait_for([&] { return src.finished(); }));
  src.stop();
  ASSERT_EQ(frames.got.size(), 12u);
  for (std::size_t t = 0; t < 12; ++t) {
    EXPECT_EQ(frames.got[t]->sequence, t);
    EXPECT_EQ(frames.got[t]->device_time_us, std::llround(t * 1e6 / 30.0));
  }
  // Frame 7 is the file's own vertices.
  surface::MeshSequenceReader r(dir.path());
  EXPECT_EQ(frames.got[7]->vertices, r.read(7).V);
  EXPECT_EQ(src.health().frames, 12u);
}

TEST(SurfacePlayback, ABadFrameIsReportedAndSkipped) {
  test::TempDir dir("surface-bad");
  write_sequence(dir.path(), 6, 0.0);
  std::ofstream(dir.path() / "frame_000003.ply", std::ios::trunc) << "ply\nformat nonsense\n";
  SurfacePlaybackOptions o;
  o.folder = dir.path();
  o.rate_hz = 60.0;  // no sequence.json: the key gives the rate
  o.realtime = false;
  o.loop = false;
  SurfacePlayback src(o);
  Frames frames;
  ASSERT_TRUE(src.start(frames.callback())) << src.health().last_error;
  ASSERT_TRUE(wait_for([&] { return src.finished(); }));
  src.stop();
  EXPECT_EQ(frames.got.size(), 5u);
  EXPECT_EQ(src.health().errors, 1u);
  EXPECT_NE(src.health().last_error.find("frame_000003.ply"), std::string::npos)
      << src.health().last_error;
}

TEST(SurfacePlayback, ErrorsNameWhatIsMissing) {
  test::TempDir dir("surface-none");
  SurfacePlaybackOptions o;
  o.folder = dir.path() / "nope";
  o.rate_hz = 30.0;
  SurfacePlayback missing(o);
  const Status s = missing.open();
  EXPECT_EQ(s.code(), Status::Code::kNotFound);
  EXPECT_NE(s.message().find("nope"), std::string::npos) << s.message();

  write_sequence(dir.path(), 3, 0.0);
  o.folder = dir.path();
  o.rate_hz = 0.0;  // and no sequence.json
  SurfacePlayback no_rate(o);
  const Status r = no_rate.open();
  EXPECT_FALSE(r);
  EXPECT_NE(r.message().find("rate"), std::string::npos) << r.message();

  std::ofstream(dir.path() / "sequence.json") << "{\"rate_hz\": -4}";
  EXPECT_THROW(sequence_rate_hz(dir.path()), Error);
}
