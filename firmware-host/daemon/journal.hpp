#pragma once
// The recorder's crash-safe journal: an append-only file of checksummed records. A take is
// written here while it runs; finalise_take() turns it into the take's files. After a SIGKILL or
// a power cut, everything before the first record that is truncated or fails its CRC-32 (at
// least all that was fsynced) survives; past a damaged record the reader resynchronises on the
// next record whose magic, length and CRC-32 hold, so one bad sector costs one record, not the
// rest of the take.
//
// The writer holds an exclusive flock(2) on the journal while the take is live; finalise_take()
// (and so `toonstage recover`) takes the same lock without waiting, so a live take is never
// finished from under the daemon that records it.
//
// Layout (little-endian): "TSJRNL1\n", then records of
//   u32 magic 0x4B525354 | u32 type | u32 payload length | u32 CRC-32 of (type, length, payload)
//   | payload
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

#include "core/common/error.hpp"

namespace toonstage::host {

enum class RecordType : std::uint32_t {
  kHeader = 1,   // JSON: take name, BVH hierarchy, rates, marker labels, config, versions
  kPose = 2,     // u64 frame, i64 capture ns, u32 n, f64 x n (BVH channels of the take skeleton)
  kMarkers = 3,  // u64 frame (the pose's), i64 capture ns, u32 n, n x (u32 id, f32 x y z residual)
  kToon = 4,     // u64 frame, i64 capture ns, JPEG bytes
  kEnd = 5,      // JSON: stats at stop
};

inline constexpr std::uint32_t kRecordMagic = 0x4B525354;
inline constexpr std::uint32_t kMaxRecordBytes = 64u << 20;
inline constexpr std::string_view kJournalMagic = "TSJRNL1\n";
inline constexpr const char* kJournalFile = "journal.tsj";

class JournalWriter {
 public:
  JournalWriter() = default;
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;

  // Creates the file (fails if it exists: a take never overwrites another) and locks it.
  Status open(const std::filesystem::path& file);
  // One write() per record: a record is either wholly in the page cache or not started.
  Status append(RecordType type, std::string_view payload);
  Status sync();   // fdatasync
  Status close();  // fdatasync, then close (and unlock)
  bool is_open() const { return fd_ >= 0; }
  std::uint64_t bytes() const { return bytes_; }

 private:
  int fd_ = -1;
  std::uint64_t bytes_ = 0;
  std::string buffer_;
  std::filesystem::path path_;
};

struct JournalReadResult {
  std::uint64_t records = 0;
  std::uint64_t valid_bytes = 0;  // where the intact prefix ends (before the first bad byte)
  std::uint64_t file_bytes = 0;
  std::uint64_t end_bytes = 0;      // where the last intact record ends
  std::uint64_t skipped_bytes = 0;  // bytes passed over between intact records
  std::uint64_t resyncs = 0;        // damaged stretches passed over
  bool clean_end = false;           // an End record was the last intact record, nothing damaged
  bool cancelled = false;           // `cancel` was set
  std::string tail_problem;         // the first problem met ("" when the whole file was intact)
};

struct JournalReadControl {
  const std::atomic<bool>* cancel = nullptr;       // checked between records
  std::atomic<std::uint64_t>* position = nullptr;  // bytes read so far (progress)
};

// Calls `on_record` for every intact record in order. Throws ParseError (file + byte offset) if
// the file is not a journal at all; damage is reported, not thrown.
JournalReadResult read_journal(
    const std::filesystem::path& file,
    const std::function<void(RecordType, std::string_view payload)>& on_record,
    JournalReadControl control = {});

// An open journal with its exclusive lock held; kBusy when a live writer (or another finaliser)
// holds it.
class JournalLock {
 public:
  JournalLock() = default;
  ~JournalLock();
  JournalLock(const JournalLock&) = delete;
  JournalLock& operator=(const JournalLock&) = delete;
  Status acquire(const std::filesystem::path& file);

 private:
  int fd_ = -1;
};

std::uint32_t crc32_of(std::uint32_t type, std::string_view payload);

}  // namespace toonstage::host
