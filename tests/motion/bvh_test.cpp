#include "core/motion/bvh.hpp"

#include "core/common/error.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <fstream>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

const char* kSmall =
    "HIERARCHY\r\n"
    "ROOT  Hips\r\n"
    "{\r\n"
    "\tOFFSET 0.0 1.0e+0 0\r\n"
    "\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\r\n"
    "\tJOINT Left Up Leg\r\n"
    "\t{\r\n"
    "\t\tOFFSET 0.1 -0.5 0\r\n"
    "\t\tCHANNELS 3 Xrotation Zrotation Yrotation\r\n"
    "\t\tEnd Site\r\n"
    "\t\t{\r\n"
    "\t\t\tOFFSET 0 -0.5 0\r\n"
    "\t\t}\r\n"
    "\t}\r\n"
    "\tJOINT Spine\r\n"
    "\t{\r\n"
    "\t\tOFFSET 0 0.3 0\r\n"
    "\t\tCHANNELS 4 Xposition Zrotation Xrotation Yrotation\r\n"
    "\t\tEnd Site\n"
    "\t\t{\n"
    "\t\t\tOFFSET 0 0.2 0\n"
    "\t\t}\n"
    "\t}\n"
    "}\n"
    "MOTION\n"
    "Frames:\t2\n"
    "Frame Time: 0.0083333333333333332\n"
    "1 2 3 10 20 30 1e1 -2.5E-1 .5 0.01 5 6 7\r\n"
    "  +1\t2 3 0 0 0 0 0 0 0 0 0 0  \r\n";

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  if (p != std::string::npos) s.replace(p, from.size(), to);
  return s;
}

// Runs the parser and returns the reported line (0 when it did not throw ParseError).
std::size_t error_line(const std::string& text) {
  try {
    parse_bvh(text, "bad.bvh");
  } catch (const ParseError& e) {
    EXPECT_EQ(e.file(), "bad.bvh");
    EXPECT_TRUE(e.line().has_value()) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.bvh:"), std::string::npos) << e.what();
    return e.line().value_or(0);
  }
  ADD_FAILURE() << "no ParseError";
  return 0;
}

}  // namespace

TEST(BvhReader, ParsesChannelsOrdersCrlfTabsAndNumberForms) {
  const MotionClip clip = parse_bvh(kSmall, "small.bvh");
  const Skeleton& s = clip.skeleton;
  ASSERT_EQ(s.size(), 5);
  EXPECT_EQ(s.joint(1).name, "Left Up Leg");
  EXPECT_TRUE(s.joint(2).is_end_site);
  EXPECT_EQ(s.joint(3).name, "Spine");
  EXPECT_EQ(s.joint(3).parent, 0);
  EXPECT_EQ(s.channel_count(), 13);
  EXPECT_EQ(s.joint(3).channels[0], Channel::kXposition);
  EXPECT_EQ(s.joint(1).channels[1], Channel::kZrotation);
  EXPECT_EQ(clip.frame_time, 0.0083333333333333332);
  ASSERT_EQ(clip.frame_count(), 2);
  EXPECT_EQ(clip.channels(0, 6), 10.0);
  EXPECT_EQ(clip.channels(0, 7), -0.25);
  EXPECT_EQ(clip.channels(0, 8), 0.5);
  EXPECT_EQ(clip.channels(1, 0), 1.0);
}

TEST(BvhReader, ReportsFileAndLineOnMalformedInput) {
  const std::string ok = kSmall;
  EXPECT_EQ(error_line(ok.substr(0, 200)), 9u);                           // truncated
  EXPECT_EQ(error_line(replace(ok, "Frames:\t2", "Frames:\t3")), 30u);    // too few
  EXPECT_EQ(error_line(replace(ok, "Frames:\t2", "Frames:\t1")), 29u);    // too many
  EXPECT_EQ(error_line(replace(ok, "1e1 -2.5E-1", "1e1 -2.5Q-1")), 28u);  // garbage
  EXPECT_EQ(error_line(replace(ok, "0.01 5 6 7", "0.01 5 6")), 28u);      // short line
  EXPECT_EQ(error_line(replace(ok, "0.01 5 6 7", "0.01 5 6 7 8")), 28u);  // long line
  EXPECT_EQ(error_line(replace(ok, "0 0 0 0  ", "0 nan 0 0  ")), 29u);    // non-finite
  EXPECT_EQ(error_line(replace(ok, "Zrotation Yrotation\r\n\t\tEnd", "Zrot Yrotation\r\n\t\tEnd")),
            9u);                                                        // channel
  EXPECT_EQ(error_line(replace(ok, "CHANNELS 4", "CHANNELS 9")), 18u);  // count
  EXPECT_EQ(error_line(replace(ok, "\t\tOFFSET 0 0.3 0\r\n", "\t\tOFSET 0 0.3 0\r\n")), 17u);
  EXPECT_EQ(error_line(replace(ok, "Frames:\t2", "Frames:\t99999999999")), 30u);  // huge
  EXPECT_EQ(error_line(replace(ok, "Frames:\t2", "Frames:\t-2")), 26u);
  EXPECT_EQ(error_line(replace(ok, "Frame Time: 0.0083333333333333332", "Frame Time: 0")), 27u);
  EXPECT_EQ(error_line(replace(ok, "Frame Time: 0.0083333333333333332", "Frame Time: 1e308")), 27u);
  EXPECT_EQ(error_line(replace(ok, "Frame Time: 0.0083333333333333332", "Frame Time: 1e-9")), 27u);
  EXPECT_EQ(error_line(replace(ok, "MOTION", "MOTON")), 25u);
  EXPECT_EQ(error_line(""), 1u);
  EXPECT_EQ(error_line(replace(ok, "}\nMOTION", "MOTION")), 24u);  // missing brace
}

TEST(BvhReader, TrustDataLinesReadsACutRecording) {
  const std::string text = replace(kSmall, "Frames:\t2", "Frames: 0");
  BvhReadOptions o;
  o.trust_data_lines = true;
  EXPECT_EQ(parse_bvh(text, "cut.bvh", o).frame_count(), 2);
}

TEST(BvhWriter, RoundTripsExactly) {
  const MotionClip clip = parse_bvh(kSmall, "small.bvh");
  const MotionClip back = parse_bvh(to_bvh_string(clip), "back.bvh");
  ASSERT_EQ(back.skeleton.size(), clip.skeleton.size());
  for (int j = 0; j < clip.skeleton.size(); ++j) {
    EXPECT_EQ(back.skeleton.joint(j).name, clip.skeleton.joint(j).name);
    EXPECT_EQ(back.skeleton.joint(j).offset, clip.skeleton.joint(j).offset);
    EXPECT_EQ(back.skeleton.joint(j).channels, clip.skeleton.joint(j).channels);
  }
  EXPECT_EQ(back.frame_time, clip.frame_time);
  EXPECT_EQ(back.channels, clip.channels);
}

TEST(BvhWriter, IncrementalWriterFinalisesTheFrameCount) {
  test::TempDir dir;
  const MotionClip clip = parse_bvh(kSmall, "small.bvh");
  const auto path = dir.path() / "rec.bvh";
  {
    BvhWriter w(path, clip.skeleton, clip.frame_time);
    for (int i = 0; i < 50; ++i) w.append(clip.frame(i % 2));
    w.flush();
    // Mid-recording the file is readable with the lenient option.
    BvhReadOptions o;
    o.trust_data_lines = true;
    EXPECT_EQ(read_bvh(path, o).frame_count(), 50);
    w.append(clip.frame(0));
    EXPECT_EQ(w.frames_written(), 51);
    std::vector<double> wrong(3);
    EXPECT_THROW(w.append(wrong), Error);
  }
  const MotionClip back = read_bvh(path);
  ASSERT_EQ(back.frame_count(), 51);
  EXPECT_EQ(back.channels.row(50), clip.channels.row(0));
  EXPECT_EQ(back.frame_time, clip.frame_time);
}

TEST(BvhReader, ZeroChannelsWithAHugeFrameCountIsRefused) {
  // No channels means no values to check a frame count against: "Frames:" alone would size the
  // clip (and everything downstream that walks its frames). Each frame is still one line.
  const std::string head =
      "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\n";
  const std::string frame_time = "Frame Time: 0.033333\n";
  EXPECT_EQ(error_line(head + "Frames: 4000000000\n" + frame_time), 12u);
  EXPECT_EQ(error_line(head + "Frames: 3\n" + frame_time + "\n\n"), 12u);
  // As many (empty) frame lines as it says: a clip of a static skeleton.
  const MotionClip c = parse_bvh(head + "Frames: 3\n" + frame_time + "\n\n\n", "static.bvh");
  EXPECT_EQ(c.frame_count(), 3);
  EXPECT_EQ(c.skeleton.channel_count(), 0);
  EXPECT_EQ(parse_bvh(head + "Frames: 0\n" + frame_time, "none.bvh").frame_count(), 0);
}
