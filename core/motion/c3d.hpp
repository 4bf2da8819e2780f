#pragma once
// C3D (biomechanics marker files, c3d.org) reading and writing.
//
// Reader: the 512-byte header, the parameter section (every group and parameter is kept) and the
// 3D point data; processor types Intel (84), DEC (85, VAX F-float converted properly, not byte
// swapped) and MIPS (86, big endian); integer storage scaled by POINT:SCALE and float storage;
// the fourth word of each point (residual in the low byte times |POINT:SCALE|, camera mask in
// the high byte, negative = invalid point); POINT:LABELS + LABELS2...; POINT:RATE, POINT:UNITS;
// analog samples are skipped by their exact size (ANALOG:USED × samples per frame); segment
// rotations of the ROTATION group (after or instead of the points, see C3dFile); frame counts
// past 65535 from TRIAL:ACTUAL_START_FIELD/ACTUAL_END_FIELD, POINT:LONG_FRAMES or an unsigned
// POINT:FRAMES. A data section shorter than the header promises is read to its last whole frame
// with a warning (as ezc3d does), never past the end of the file.
//
// The parameter section runs from the header's parameter block to its data block (the
// section's own block count only when the header has no data block); the walk stops there even
// when the last entry's "next" points further (as SGI writers leave it). A "next" that goes
// backwards or lands inside its own entry is an error.
//
// Malformed input throws ParseError with the file and the byte offset of the problem. Every
// length in the file is checked against the bytes it can occupy (a parameter against the
// parameter section, frames against the data after their start) before it is used for an
// allocation.
//
// Writer: Intel byte order, float storage (POINT:SCALE = -1), no analog; C3dWriter writes
// frames as they come and patches the frame counts (header, POINT:FRAMES and
// TRIAL:ACTUAL_END_FIELD for long recordings) on finish().
#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace toonstage::motion {

enum class C3dProcessor { kIntel = 84, kDec = 85, kMips = 86 };
const char* to_string(C3dProcessor p);  // "intel", "dec", "mips"

struct C3dParameter {
  std::string group;
  std::string name;
  int type = 0;                      // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dimensions;       // as stored (first dimension varies fastest)
  std::vector<double> numbers;       // type 1, 2, 4: the values (int16 as signed)
  std::vector<std::string> strings;  // type -1: one string per column, trailing spaces trimmed
  std::string description;
  std::uint64_t offset = 0;  // byte offset of the entry in the file
};

struct C3dFile {
  C3dProcessor processor = C3dProcessor::kIntel;
  bool float_storage = true;
  double point_scale = -1.0;     // POINT:SCALE (negative: float storage)
  double rate = 0.0;             // Hz (POINT:RATE, else the header)
  std::string units = "mm";      // POINT:UNITS
  std::int64_t first_frame = 1;  // 1-based, as in the header
  int analog_per_frame = 0;      // analog samples per 3D frame over all channels
  double analog_rate = 0.0;
  std::vector<std::string> labels;  // one per point, in file order
  std::vector<std::string> warnings;

  // frames × (3·points): x y z of point m at columns 3m..3m+2, in `units`. Invalid points keep
  // the stored coordinates (usually 0) and have valid == 0.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> points;
  // frames × points.
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> residuals;
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> valid;

  // Segment rotations (the ROTATION group, as ezc3d reads and writes it): ROTATION:USED
  // segments, from block ROTATION:DATA_START on, `rotation_ratio` rotation frames per point
  // frame; each frame holds per segment a 4×4 matrix (16 floats, column by column, in the
  // file's processor format) and a reliability float. Empty when the file has none.
  std::vector<std::string> rotation_labels;  // ROTATION:LABELS (+LABELS2...), one per segment
  double rotation_rate = 0.0;                // Hz (ROTATION:RATE, else ratio × rate)
  int rotation_ratio = 0;                    // ROTATION:RATIO, else RATE / POINT:RATE
  // rotation frames × (16·segments): segment s's matrix, column-major, at columns 16s..16s+15.
  // Invalid rotations keep the stored values and have rotation_valid == 0.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rotations;
  // rotation frames × segments: the reliability as stored; -1 where the rotation is invalid
  // (a negative reliability or a non-finite value).
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rotation_reliability;
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rotation_valid;

  std::vector<C3dParameter> parameters;

  int point_count() const { return static_cast<int>(labels.size()); }
  // Point frames. A file with rotations and no points has as many as its rotations span.
  int frame_count() const { return static_cast<int>(points.rows()); }
  int rotation_count() const { return static_cast<int>(rotation_labels.size()); }
  int rotation_frame_count() const { return static_cast<int>(rotations.rows()); }
  Eigen::Matrix4d rotation(int frame, int segment) const {
    return Eigen::Map<const Eigen::Matrix4d>(rotations.row(frame).data() + 16 * segment);
  }
  // The parameter GROUP:NAME (case-insensitive), or nullptr.
  const C3dParameter* parameter(const std::string& group, const std::string& name) const;
  int label_index(const std::string& label) const;  // -1 when absent
  Eigen::Vector3d point(int frame, int marker) const {
    return points.row(frame).segment<3>(3 * marker).transpose();
  }
};

struct C3dReadOptions {
  bool read_points = true;  // false: header and parameters only (for `info`)
  // Read every whole frame the data section holds, whatever the header says (a recording that
  // was cut before C3dWriter::finish()); a difference is logged as a warning.
  bool trust_data_size = false;
};

C3dFile read_c3d(const std::filesystem::path& path, const C3dReadOptions& options = {});
C3dFile parse_c3d(std::span<const std::uint8_t> bytes, const std::string& name,
                  const C3dReadOptions& options = {});

// Incremental C3D writer for recording (virtual) markers.
class C3dWriter {
 public:
  C3dWriter(const std::filesystem::path& path, std::vector<std::string> labels, double rate,
            std::string units = "mm");
  ~C3dWriter();
  C3dWriter(const C3dWriter&) = delete;
  C3dWriter& operator=(const C3dWriter&) = delete;

  // One frame: 3·labels values (x y z per marker), and per marker a validity flag (empty = all
  // valid) and residual (empty = 0).
  void append(std::span<const double> xyz, std::span<const std::uint8_t> valid = {},
              std::span<const float> residuals = {});
  // Pushes appended frames to the file (readable with C3dReadOptions::trust_data_size).
  void flush();
  void finish();
  std::int64_t frames_written() const { return frames_; }

 private:
  std::filesystem::path path_;
  std::size_t markers_;
  std::ofstream out_;
  std::int64_t frames_ = 0;
  std::streamoff header_last_frame_ = 0;
  std::streamoff point_frames_ = 0;
  std::streamoff trial_end_ = 0;
  std::vector<float> buf_;
  bool finished_ = false;
};

// Writes a whole file (labels, points, valid, residuals and rate of `file`).
void write_c3d(const std::filesystem::path& path, const C3dFile& file);

}  // namespace toonstage::motion
