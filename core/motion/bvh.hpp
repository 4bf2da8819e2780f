#pragma once
// BVH (Biovision Hierarchy) reading and writing.
//
// Reader: any number (0..6) and order of channels per joint, position channels on any joint,
// `End Site`, spaces/tabs/CR/CRLF, scientific notation, joint names with spaces, `Frame Time`
// kept at full precision. One frame per line, exactly channel_count values each. Joints come out
// in file order (depth first, parents first), so a frame row is the file's data line as is.
// Malformed input (unknown keyword or channel, missing brace, wrong value count, garbage or
// non-finite number, fewer or more data lines than `Frames:`) throws ParseError with file and
// line. Memory is bounded by the file: a huge declared `Frames:` is never trusted for allocation.
//
// Writer: position channels of a joint are written as they are in the Skeleton, and the
// skeleton's channel semantics hold (they ADD to OFFSET, see skeleton.hpp). For stretched
// skeletons use stretchable_skeleton() + stretched_frame(): every animated joint gets position
// channels and OFFSET 0 0 0, so readers that add position channels to OFFSET (three.js) and
// readers that replace OFFSET with them (Blender) read the same pose. Numbers are written in the
// shortest form that reads back to the same double, unless `decimals` asks otherwise.
#include "core/motion/skeleton.hpp"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <string_view>

namespace toonstage::motion {

// The frame times the reader and writer accept, in seconds (1 MHz .. one frame an hour).
inline constexpr double kMinFrameTime = 1e-6;
inline constexpr double kMaxFrameTime = 3600.0;

struct BvhReadOptions {
  // Accept a data section whose line count differs from `Frames:` (a recording cut short);
  // the data lines win and a warning is logged. Off by default: a mismatch is an error.
  bool trust_data_lines = false;
};

// Reads a BVH file. Throws ParseError (file:line) on malformed input, Error if unreadable.
MotionClip read_bvh(const std::filesystem::path& path, const BvhReadOptions& options = {});
// Parses BVH text; `name` is used in error messages.
MotionClip parse_bvh(std::string_view text, const std::string& name,
                     const BvhReadOptions& options = {});

struct BvhWriteOptions {
  int decimals = -1;  // -1: shortest round-trip form; else fixed with that many decimals
  bool tabs = true;   // indent with tabs (else two spaces)
};

// Writes a whole clip (throws Error when the file cannot be written).
void write_bvh(const std::filesystem::path& path, const MotionClip& clip,
               const BvhWriteOptions& options = {});
std::string to_bvh_string(const MotionClip& clip, const BvhWriteOptions& options = {});

// Incremental writer for recording: the header goes out at construction with a placeholder
// frame count, frames are appended as they come, finish() (or the destructor) writes the real
// count in place. A file whose writer never finished says "Frames: 0" with frames after it;
// read it with BvhReadOptions::trust_data_lines.
class BvhWriter {
 public:
  BvhWriter(const std::filesystem::path& path, const Skeleton& skeleton, double frame_time,
            const BvhWriteOptions& options = {});
  ~BvhWriter();
  BvhWriter(const BvhWriter&) = delete;
  BvhWriter& operator=(const BvhWriter&) = delete;

  // One frame of skeleton.channel_count() values, in the skeleton's channel order.
  void append(std::span<const double> frame);
  // Flushes what was appended so far (the file stays readable with trust_data_lines).
  void flush();
  // Writes the frame count and closes the file. Further appends throw.
  void finish();
  std::int64_t frames_written() const { return frames_; }

 private:
  std::filesystem::path path_;
  Skeleton skeleton_;
  BvhWriteOptions options_;
  std::ofstream out_;
  std::streamoff count_pos_ = 0;
  std::int64_t frames_ = 0;
  std::vector<int> order_;  // joints in depth-first file order
  std::string line_;
  bool finished_ = false;
};

// A copy of `skeleton` fit for a stretched pose: every animated joint gets the channels
// Xposition Yposition Zposition followed by its original rotation channels (in their order) and
// OFFSET 0 0 0; end sites keep their offsets (BVH cannot animate them).
Skeleton stretchable_skeleton(const Skeleton& skeleton);

// One frame of `stretchable` (made by stretchable_skeleton(source)) that puts every animated
// joint at `positions` (#joints by 3, global) with the joint rotations of `source_frame`.
void stretched_frame(const Skeleton& source, std::span<const double> source_frame,
                     const Skeleton& stretchable, const Eigen::MatrixX3d& positions,
                     std::span<double> out);

}  // namespace toonstage::motion
