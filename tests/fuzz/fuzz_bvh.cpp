// libFuzzer target: the BVH reader (core/motion/bvh.hpp, parse_bvh).
// Properties: malformed text is rejected only with a located ParseError; an accepted clip has
// one row of channel_count() values per frame and a positive finite frame time, survives
// forward kinematics, and reads back identically after to_bvh_string().
#include <string>
#include <string_view>

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

using toonstage::fuzz::check;

void check_clip(const toonstage::motion::MotionClip& clip) {
  check(clip.channels.cols() == clip.skeleton.channel_count(), "row width != channel_count");
  check(clip.frame_time >= toonstage::motion::kMinFrameTime &&
            clip.frame_time <= toonstage::motion::kMaxFrameTime,
        "frame time outside the documented range");
  check(clip.skeleton.size() > 0, "accepted a clip without joints");
  for (const auto& j : clip.skeleton.joints()) {
    check(j.parent < clip.skeleton.size(), "parent index out of range");
    check(j.first_channel + static_cast<int>(j.channels.size()) <= clip.skeleton.channel_count(),
          "joint channels past the frame row");
  }
  if (clip.frame_count() > 0)
    (void)toonstage::motion::joint_positions(clip.skeleton, clip.frame(0));
}

void roundtrip(const toonstage::motion::MotionClip& clip) {
  const std::string text = toonstage::motion::to_bvh_string(clip);
  toonstage::motion::MotionClip back;
  try {
    back = toonstage::motion::parse_bvh(text, "roundtrip.bvh");
  } catch (const toonstage::ParseError& e) {
    throw toonstage::fuzz::PropertyViolation(std::string("written clip does not read back: ") +
                                             e.what());
  }
  check(back.skeleton.size() == clip.skeleton.size(), "round trip changed the joint count");
  check(back.skeleton.channel_count() == clip.skeleton.channel_count(),
        "round trip changed the channel count");
  check(back.frame_time == clip.frame_time, "round trip changed the frame time");
  check(back.channels == clip.channels, "round trip changed channel values");
  for (int j = 0; j < clip.skeleton.size(); ++j) {
    const auto& a = clip.skeleton.joint(j);
    const auto& b = back.skeleton.joint(j);
    check(a.name == b.name && a.parent == b.parent && a.channels == b.channels &&
              a.is_end_site == b.is_end_site && a.offset == b.offset,
          "round trip changed joint " + a.name);
  }
}

}  // namespace

TOONSTAGE_FUZZ_TARGET(bvh) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  // Both reading modes: strict (Frames: must match) and recovery of a cut-short recording.
  for (const bool trust : {false, true}) {
    toonstage::motion::BvhReadOptions options;
    options.trust_data_lines = trust;
    toonstage::motion::MotionClip clip;
    try {
      clip = toonstage::motion::parse_bvh(text, "fuzz.bvh", options);
    } catch (const toonstage::ParseError& e) {
      toonstage::fuzz::check_located(e.what(), "fuzz.bvh");
      continue;
    }
    check_clip(clip);
    roundtrip(clip);
  }
  return 0;
}
