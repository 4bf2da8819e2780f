#include "firmware-host/daemon/journal.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

namespace toonstage::host {

namespace {
void put_u32(std::string& s, std::uint32_t v) {
  char b[4];
  std::memcpy(b, &v, 4);
  s.append(b, 4);
}
std::uint32_t get_u32(const char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
Status io_error(const std::string& what, const std::filesystem::path& p) {
  return {Status::Code::kIo, what + " " + p.string() + ": " + std::strerror(errno)};
}
}  // namespace

std::uint32_t crc32_of(std::uint32_t type, std::string_view payload) {
  unsigned char head[8];
  const auto len = static_cast<std::uint32_t>(payload.size());
  std::memcpy(head, &type, 4);
  std::memcpy(head + 4, &len, 4);
  uLong c = crc32(0L, Z_NULL, 0);
  c = crc32(c, head, 8);
  c = crc32(c, reinterpret_cast<const Bytef*>(payload.data()), static_cast<uInt>(payload.size()));
  return static_cast<std::uint32_t>(c);
}

JournalWriter::~JournalWriter() {
  (void)close();
}

Status JournalWriter::open(const std::filesystem::path& file) {
  if (fd_ >= 0) return {Status::Code::kBusy, "journal already open"};
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0640);
  if (fd_ < 0) return io_error("cannot create journal", file);
  path_ = file;
  bytes_ = 0;
  const ssize_t n = ::write(fd_, kJournalMagic.data(), kJournalMagic.size());
  if (n != static_cast<ssize_t>(kJournalMagic.size())) return io_error("cannot write", file);
  bytes_ = kJournalMagic.size();
  return Status::ok();
}

Status JournalWriter::append(RecordType type, std::string_view payload) {
  if (fd_ < 0) return {Status::Code::kInternal, "journal not open"};
  if (payload.size() > kMaxRecordBytes) {
    return {Status::Code::kInvalidArgument, "journal record too large"};
  }
  const auto t = static_cast<std::uint32_t>(type);
  buffer_.clear();
  put_u32(buffer_, kRecordMagic);
  put_u32(buffer_, t);
  put_u32(buffer_, static_cast<std::uint32_t>(payload.size()));
  put_u32(buffer_, crc32_of(t, payload));
  buffer_.append(payload);
  std::size_t off = 0;
  while (off < buffer_.size()) {
    const ssize_t n = ::write(fd_, buffer_.data() + off, buffer_.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return io_error("cannot append to journal", path_);
    }
    off += static_cast<std::size_t>(n);
  }
  bytes_ += buffer_.size();
  return Status::ok();
}

Status JournalWriter::sync() {
  if (fd_ < 0) return Status::ok();
  if (::fdatasync(fd_) != 0) return io_error("cannot sync journal", path_);
  return Status::ok();
}

Status JournalWriter::close() {
  if (fd_ < 0) return Status::ok();
  Status s = sync();
  ::close(fd_);
  fd_ = -1;
  return s;
}

JournalReadResult read_journal(
    const std::filesystem::path& file,
    const std::function<void(RecordType, std::string_view payload)>& on_record) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("cannot open journal " + file.string());
  JournalReadResult r;
  std::error_code ec;
  r.file_bytes = std::filesystem::file_size(file, ec);
  char magic[8];
  if (!in.read(magic, 8) || std::string_view(magic, 8) != kJournalMagic) {
    throw ParseError(file.string(), ParseError::AtByte{0}, "not a toonstage journal");
  }
  std::uint64_t pos = 8;
  r.valid_bytes = pos;
  std::vector<char> payload;
  RecordType last = RecordType::kHeader;
  auto stop = [&](const std::string& why) {
    r.tail_problem = "byte " + std::to_string(pos) + ": " + why;
  };
  while (true) {
    char head[16];
    in.read(head, 16);
    const auto got = in.gcount();
    if (got == 0) break;
    if (got < 16) {
      stop("truncated record header");
      break;
    }
    const std::uint32_t magic_v = get_u32(head), type = get_u32(head + 4), len = get_u32(head + 8),
                        crc = get_u32(head + 12);
    if (magic_v != kRecordMagic) {
      stop("bad record magic");
      break;
    }
    if (len > kMaxRecordBytes || pos + 16 + len > r.file_bytes) {
      stop("record length " + std::to_string(len) + " runs past the end of the file");
      break;
    }
    payload.resize(len);
    if (len > 0 && !in.read(payload.data(), len)) {
      stop("truncated record");
      break;
    }
    const std::string_view pv(payload.data(), len);
    if (crc32_of(type, pv) != crc) {
      stop("CRC mismatch");
      break;
    }
    if (type < 1 || type > 5) {
      stop("unknown record type " + std::to_string(type));
      break;
    }
    last = static_cast<RecordType>(type);
    on_record(last, pv);
    ++r.records;
    pos += 16 + len;
    r.valid_bytes = pos;
  }
  r.clean_end = r.records > 0 && last == RecordType::kEnd && r.tail_problem.empty();
  return r;
}

}  // namespace toonstage::host
