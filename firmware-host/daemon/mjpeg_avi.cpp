#include "firmware-host/daemon/mjpeg_avi.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace toonstage::host {

namespace {

void put32(std::string& s, std::uint32_t v) {
  char b[4];
  std::memcpy(b, &v, 4);
  s.append(b, 4);
}
void put16(std::string& s, std::uint16_t v) {
  char b[2];
  std::memcpy(b, &v, 2);
  s.append(b, 2);
}
void fourcc(std::string& s, const char* c) {
  s.append(c, 4);
}

// Header offsets patched by finish() (see open()).
constexpr std::uint64_t kRiffSize = 4;
constexpr std::uint64_t kAvihTotalFrames = 12 + 12 + 8 + 16;
constexpr std::uint64_t kAvihSuggested = 12 + 12 + 8 + 28;
constexpr std::uint64_t kStrhLength = 12 + 12 + 8 + 56 + 12 + 8 + 32;
constexpr std::uint64_t kStrhSuggested = kStrhLength + 4;
constexpr std::uint64_t kHeaderBytes = 12 + 12 + 8 + 56 + 12 + 8 + 56 + 8 + 40;

}  // namespace

bool jpeg_size(std::string_view j, int* width, int* height) {
  const auto* p = reinterpret_cast<const unsigned char*>(j.data());
  const std::size_t n = j.size();
  if (n < 4 || p[0] != 0xFF || p[1] != 0xD8) return false;
  std::size_t i = 2;
  while (i + 4 <= n) {
    if (p[i] != 0xFF) return false;
    const unsigned m = p[i + 1];
    if (m == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (m == 0xD8 || m == 0x01 || (m >= 0xD0 && m <= 0xD7)) {
      i += 2;
      continue;
    }
    const std::size_t len = (std::size_t{p[i + 2]} << 8) | p[i + 3];
    if (len < 2 || i + 2 + len > n) return false;
    const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
    if (sof) {
      if (len < 7) return false;
      *height = (p[i + 5] << 8) | p[i + 6];
      *width = (p[i + 7] << 8) | p[i + 8];
      return *width > 0 && *height > 0;
    }
    if (m == 0xDA || m == 0xD9) return false;  // scan data before any SOF
    i += 2 + len;
  }
  return false;
}

MjpegAviWriter::~MjpegAviWriter() {
  if (fd_ >= 0) ::close(fd_);
}

Status MjpegAviWriter::write_all(std::string_view b) {
  std::size_t off = 0;
  while (off < b.size()) {
    const ssize_t n = ::write(fd_, b.data() + off, b.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return {Status::Code::kIo, "cannot write " + path_.string() + ": " + std::strerror(errno)};
    }
    off += static_cast<std::size_t>(n);
  }
  bytes_ += b.size();
  return Status::ok();
}

Status MjpegAviWriter::patch_u32(std::uint64_t at, std::uint32_t v) {
  if (::pwrite(fd_, &v, 4, static_cast<off_t>(at)) != 4) {
    return {Status::Code::kIo, "cannot write " + path_.string() + ": " + std::strerror(errno)};
  }
  return Status::ok();
}

Status MjpegAviWriter::open(const std::filesystem::path& file, int width, int height, double fps) {
  if (fd_ >= 0) return {Status::Code::kBusy, "video writer already open"};
  if (width <= 0 || height <= 0 || width > 65535 || height > 65535 || !(fps > 0)) {
    return {Status::Code::kInvalidArgument, "bad video size or rate"};
  }
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd_ < 0) {
    return {Status::Code::kIo, "cannot create " + file.string() + ": " + std::strerror(errno)};
  }
  path_ = file;
  width_ = width;
  height_ = height;
  bytes_ = 0;
  index_.clear();
  max_chunk_ = 0;
  // fps as rate/scale: 1000 ticks a second resolves 29.97.
  std::uint32_t rate = static_cast<std::uint32_t>(std::lround(fps * 1000.0)), scale = 1000;
  if (rate % 1000 == 0) rate /= 1000, scale = 1;
  const auto w = static_cast<std::uint32_t>(width), h = static_cast<std::uint32_t>(height);
  std::string s;
  fourcc(s, "RIFF");
  put32(s, 0);  // patched
  fourcc(s, "AVI ");
  fourcc(s, "LIST");
  put32(s, 4 + 8 + 56 + 12 + 8 + 56 + 8 + 40);
  fourcc(s, "hdrl");
  fourcc(s, "avih");
  put32(s, 56);
  put32(s, static_cast<std::uint32_t>(std::lround(1e6 / fps)));  // dwMicroSecPerFrame
  put32(s, 0);                                                   // dwMaxBytesPerSec
  put32(s, 0);                                                   // dwPaddingGranularity
  put32(s, 0x10);                                                // AVIF_HASINDEX
  put32(s, 0);                                                   // dwTotalFrames (patched)
  put32(s, 0);                                                   // dwInitialFrames
  put32(s, 1);                                                   // dwStreams
  put32(s, 0);                                                   // dwSuggestedBufferSize
  put32(s, w);
  put32(s, h);
  for (int i = 0; i < 4; ++i) put32(s, 0);
  fourcc(s, "LIST");
  put32(s, 4 + 8 + 56 + 8 + 40);
  fourcc(s, "strl");
  fourcc(s, "strh");
  put32(s, 56);
  fourcc(s, "vids");
  fourcc(s, "MJPG");
  put32(s, 0);  // dwFlags
  put16(s, 0);  // wPriority
  put16(s, 0);  // wLanguage
  put32(s, 0);  // dwInitialFrames
  put32(s, scale);
  put32(s, rate);
  put32(s, 0);           // dwStart
  put32(s, 0);           // dwLength (patched)
  put32(s, 0);           // dwSuggestedBufferSize (patched)
  put32(s, 0xFFFFFFFF);  // dwQuality: default
  put32(s, 0);           // dwSampleSize: variable
  put16(s, 0);
  put16(s, 0);
  put16(s, static_cast<std::uint16_t>(w));
  put16(s, static_cast<std::uint16_t>(h));
  fourcc(s, "strf");
  put32(s, 40);
  put32(s, 40);  // biSize
  put32(s, w);
  put32(s, h);
  put16(s, 1);   // biPlanes
  put16(s, 24);  // biBitCount
  fourcc(s, "MJPG");
  put32(s, w * h * 3);  // biSizeImage
  for (int i = 0; i < 4; ++i) put32(s, 0);
  if (s.size() != kHeaderBytes) return {Status::Code::kInternal, "AVI header size"};
  fourcc(s, "LIST");
  put32(s, 0);  // movi size (patched)
  movi_fourcc_ = s.size();
  fourcc(s, "movi");
  return write_all(s);
}

Status MjpegAviWriter::add(std::string_view jpeg) {
  if (fd_ < 0) return {Status::Code::kInternal, "video writer not open"};
  const std::uint64_t padded = jpeg.size() + (jpeg.size() & 1);
  if (bytes_ + 8 + padded + index_.size() + 16 + 8 > kMaxBytes) {
    return {Status::Code::kUnsupported, path_.string() + ": an AVI 1.0 file holds no more frames"};
  }
  std::string head;
  fourcc(head, "00dc");
  put32(head, static_cast<std::uint32_t>(jpeg.size()));
  const std::uint64_t at = bytes_;
  if (Status s = write_all(head); !s) return s;
  if (Status s = write_all(jpeg); !s) return s;
  if (jpeg.size() & 1) {
    if (Status s = write_all(std::string_view("\0", 1)); !s) return s;
  }
  fourcc(index_, "00dc");
  put32(index_, 0x10);  // AVIIF_KEYFRAME
  put32(index_, static_cast<std::uint32_t>(at - movi_fourcc_));
  put32(index_, static_cast<std::uint32_t>(jpeg.size()));
  max_chunk_ = std::max(max_chunk_, static_cast<std::uint32_t>(jpeg.size()));
  return Status::ok();
}

Status MjpegAviWriter::finish() {
  if (fd_ < 0) return Status::ok();
  const std::uint64_t movi_end = bytes_;
  std::string idx;
  fourcc(idx, "idx1");
  put32(idx, static_cast<std::uint32_t>(index_.size()));
  idx += index_;
  Status s = write_all(idx);
  const auto n = static_cast<std::uint32_t>(frames());
  if (s) s = patch_u32(kRiffSize, static_cast<std::uint32_t>(bytes_ - 8));
  if (s) s = patch_u32(movi_fourcc_ - 4, static_cast<std::uint32_t>(movi_end - movi_fourcc_));
  if (s) s = patch_u32(kAvihTotalFrames, n);
  if (s) s = patch_u32(kAvihSuggested, max_chunk_ + 8);
  if (s) s = patch_u32(kStrhLength, n);
  if (s) s = patch_u32(kStrhSuggested, max_chunk_ + 8);
  if (s && ::fdatasync(fd_) != 0) {
    s = {Status::Code::kIo, "cannot sync " + path_.string() + ": " + std::strerror(errno)};
  }
  if (::close(fd_) != 0 && s) {
    s = {Status::Code::kIo, "cannot close " + path_.string() + ": " + std::strerror(errno)};
  }
  fd_ = -1;
  return s;
}

}  // namespace toonstage::host
