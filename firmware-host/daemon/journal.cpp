#include "firmware-host/daemon/journal.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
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
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    Status s = io_error("cannot lock journal", file);
    ::close(fd_);
    fd_ = -1;
    return s;
  }
  path_ = file;
  bytes_ = 0;
  const ssize_t n = ::write(fd_, kJournalMagic.data(), kJournalMagic.size());
  if (n != static_cast<ssize_t>(kJournalMagic.size())) {
    Status s = io_error("cannot write", file);
    ::close(fd_);
    fd_ = -1;
    return s;
  }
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
  if (::close(fd_) != 0 && s) s = io_error("cannot close journal", path_);
  fd_ = -1;
  return s;
}

namespace {

// One record at `pos`, validated (magic, type, length within the file, CRC); "" when intact.
std::string try_record(int fd, std::uint64_t pos, std::uint64_t file_bytes,
                       std::vector<char>* payload, std::uint32_t* type_out) {
  char head[16];
  if (pos + 16 > file_bytes) return "truncated record header";
  if (::pread(fd, head, 16, static_cast<off_t>(pos)) != 16) return "truncated record header";
  const std::uint32_t magic_v = get_u32(head), type = get_u32(head + 4), len = get_u32(head + 8),
                      crc = get_u32(head + 12);
  if (magic_v != kRecordMagic) return "bad record magic";
  if (len > kMaxRecordBytes || pos + 16 + len > file_bytes) {
    return "record length " + std::to_string(len) + " runs past the end of the file";
  }
  payload->resize(len);
  std::size_t got = 0;
  while (got < len) {
    const ssize_t n =
        ::pread(fd, payload->data() + got, len - got, static_cast<off_t>(pos + 16 + got));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return "truncated record";
    got += static_cast<std::size_t>(n);
  }
  if (crc32_of(type, std::string_view(payload->data(), len)) != crc) return "CRC mismatch";
  if (type < 1 || type > 5) return "unknown record type " + std::to_string(type);
  *type_out = type;
  return "";
}

// The next offset after `from` where an intact record starts; file_bytes if there is none.
std::uint64_t resync(int fd, std::uint64_t from, std::uint64_t file_bytes,
                     std::vector<char>* payload) {
  char magic[4];
  std::memcpy(magic, &kRecordMagic, 4);
  std::vector<char> buf(1 << 20);
  std::uint64_t at = from;
  while (at + 16 <= file_bytes) {
    const std::size_t want =
        static_cast<std::size_t>(std::min<std::uint64_t>(buf.size(), file_bytes - at));
    const ssize_t n = ::pread(fd, buf.data(), want, static_cast<off_t>(at));
    if (n < 4) break;
    for (std::size_t i = 0; i + 4 <= static_cast<std::size_t>(n); ++i) {
      if (std::memcmp(buf.data() + i, magic, 4) != 0) continue;
      std::uint32_t type = 0;
      if (try_record(fd, at + i, file_bytes, payload, &type).empty()) return at + i;
    }
    at += static_cast<std::uint64_t>(n) - 3;  // a magic may straddle the chunks
  }
  return file_bytes;
}

}  // namespace

JournalReadResult read_journal(
    const std::filesystem::path& file,
    const std::function<void(RecordType, std::string_view payload)>& on_record,
    JournalReadControl control) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open journal " + file.string() + ": " + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  JournalReadResult r;
  struct stat st {};
  if (::fstat(fd, &st) == 0) r.file_bytes = static_cast<std::uint64_t>(st.st_size);
  char magic[8];
  if (::pread(fd, magic, 8, 0) != 8 || std::string_view(magic, 8) != kJournalMagic) {
    throw ParseError(file.string(), ParseError::AtByte{0}, "not a toonstage journal");
  }
  std::uint64_t pos = 8;
  r.valid_bytes = r.end_bytes = pos;
  std::vector<char> payload;
  RecordType last = RecordType::kHeader;
  bool damaged = false;
  while (pos < r.file_bytes) {
    if (control.cancel && control.cancel->load()) {
      r.cancelled = true;
      break;
    }
    std::uint32_t type = 0;
    const std::string why = try_record(fd, pos, r.file_bytes, &payload, &type);
    if (why.empty()) {
      last = static_cast<RecordType>(type);
      on_record(last, std::string_view(payload.data(), payload.size()));
      ++r.records;
      pos += 16 + payload.size();
      r.end_bytes = pos;
      if (!damaged) r.valid_bytes = pos;
      if (control.position) control.position->store(pos);
      continue;
    }
    if (!damaged) r.tail_problem = "byte " + std::to_string(pos) + ": " + why;
    damaged = true;
    const std::uint64_t next = resync(fd, pos + 1, r.file_bytes, &payload);
    r.skipped_bytes += next - pos;
    if (next >= r.file_bytes) break;
    ++r.resyncs;
    pos = next;
  }
  if (control.position) control.position->store(r.file_bytes);
  r.clean_end = r.records > 0 && last == RecordType::kEnd && !damaged && !r.cancelled;
  return r;
}

JournalLock::~JournalLock() {
  if (fd_ >= 0) ::close(fd_);
}

Status JournalLock::acquire(const std::filesystem::path& file) {
  if (fd_ >= 0) return Status::ok();
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return io_error("cannot open", file);
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    ::close(fd);
    if (e == EWOULDBLOCK) {
      return {Status::Code::kBusy, file.string() +
                                       " is locked: the take is live (a daemon is recording or "
                                       "finishing it)"};
    }
    errno = e;
    return io_error("cannot lock", file);
  }
  fd_ = fd;
  return Status::ok();
}

}  // namespace toonstage::host
