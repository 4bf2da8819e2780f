#pragma once
// A small MJPEG-in-AVI (RIFF, AVI 1.0) writer that stores JPEG bytes as they are: the recorder's
// toon frames are JPEGs already, and OpenCV's VideoWriter only takes decoded images (a decode
// and a re-encode per frame, the cost that made finishing a take take minutes).
//
// Layout written (little-endian, every chunk padded to an even size):
//   RIFF 'AVI '
//     LIST 'hdrl'  avih (MainAVIHeader, AVIF_HASINDEX)
//                  LIST 'strl'  strh ('vids' 'MJPG', rate/scale = fps)  strf (BITMAPINFOHEADER)
//     LIST 'movi'  '00dc' chunk per frame (the JPEG bytes)
//     idx1         one AVIIF_KEYFRAME entry per frame (offsets from the 'movi' fourcc)
// The headers' sizes and frame counts are patched in by finish(). AVI 1.0 offsets are 32-bit:
// add() refuses a frame that would take the file past kMaxBytes (about 3.9 GiB, ~2 h of
// 640x360 toon frames at 30 fps); the caller says so in take.json.
// Every write is checked; a failure (ENOSPC, EFBIG) is a Status naming the file and errno.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.hpp"

namespace toonstage::host {

// Width and height from a baseline/progressive JPEG's SOFn marker; false if none is found.
bool jpeg_size(std::string_view jpeg, int* width, int* height);

class MjpegAviWriter {
 public:
  static constexpr std::uint64_t kMaxBytes = 0xF8000000ull;

  MjpegAviWriter() = default;
  ~MjpegAviWriter();
  MjpegAviWriter(const MjpegAviWriter&) = delete;
  MjpegAviWriter& operator=(const MjpegAviWriter&) = delete;

  // Creates (truncates) `file`; the frame size is every frame's (the first JPEG's).
  Status open(const std::filesystem::path& file, int width, int height, double fps);
  // One frame of JPEG bytes. kUnsupported when the file would pass kMaxBytes.
  Status add(std::string_view jpeg);
  // Writes idx1, patches the headers, fdatasyncs and closes.
  Status finish();
  bool is_open() const { return fd_ >= 0; }
  std::uint64_t frames() const { return index_.size() / 16; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  Status write_all(std::string_view bytes);
  Status patch_u32(std::uint64_t at, std::uint32_t v);

  int fd_ = -1;
  std::filesystem::path path_;
  int width_ = 0, height_ = 0;
  std::uint64_t bytes_ = 0;        // written so far
  std::uint64_t movi_fourcc_ = 0;  // offset of 'movi' (idx1 offsets count from here)
  std::uint32_t max_chunk_ = 0;
  std::string index_;  // idx1 entries
};

}  // namespace toonstage::host
