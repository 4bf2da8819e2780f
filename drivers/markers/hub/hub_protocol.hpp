#pragma once
// The marker hub wire protocol (docs/hub-protocol.md), written once and used by both ends: the
// libusb backend (host side) and the hub firmware emulator in sim/ (hub side), so the emulator
// exercises this decoder byte for byte.
//
// A packet on the wire is COBS(header | payload | crc32) followed by one 0x00 delimiter:
//   header  = version u8 | type u8 | seq u16 | length u16    (little endian)
//   crc32   = CRC-32/ISO-HDLC (zlib's) over header + payload, little endian
// The delimiter lets a receiver resynchronise after any corruption at the next 0x00.
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

namespace toonstage::drivers::hub {

inline constexpr std::uint8_t kProtocolVersion = 1;
inline constexpr std::size_t kHeaderSize = 6;
inline constexpr std::size_t kCrcSize = 4;
inline constexpr std::size_t kMaxPayload = 4096;
// Largest COBS frame a receiver must accept (one overhead byte per 254, plus the delimiter).
inline constexpr std::size_t kMaxFrame =
    kHeaderSize + kMaxPayload + kCrcSize + (kHeaderSize + kMaxPayload + kCrcSize) / 254 + 2;
inline constexpr std::size_t kMarkerWireSize = 18;  // id u16 + x, y, z, residual f32
inline constexpr std::size_t kMarkerHeaderSize = 19;
inline constexpr std::size_t kMaxMarkers = (kMaxPayload - kMarkerHeaderSize) / kMarkerWireSize;

enum class MsgType : std::uint8_t {
  kHello = 0x01,  // host -> hub
  kSetRate = 0x02,
  kStart = 0x03,
  kStop = 0x04,
  kSetTrigger = 0x05,
  kTimeSync = 0x06,
  kAck = 0x80,  // hub -> host
  kIdentify = 0x81,
  kTimeSyncReply = 0x86,
  kMarkers = 0xA0,
  kTelemetry = 0xB0,
  kError = 0xEE,
};

// Capability bits of Identify::capabilities.
enum Capability : std::uint32_t {
  kCapExternalTrigger = 1u << 0,  // can expose on an external sync edge
  kCapTriggerOut = 1u << 1,       // can drive the stage trigger line
  kCapTimeSync = 1u << 2,         // answers TimeSync
  kCapTelemetry = 1u << 3,        // sends Telemetry
  kCapResiduals = 1u << 4,        // residuals are meaningful
};

enum class TriggerMode : std::uint8_t { kFreeRun = 0, kExternal = 1, kMaster = 2 };

enum class ErrorCode : std::uint8_t {
  kUnknownCommand = 1,
  kBadArgument = 2,
  kBadState = 3,
  kVersionMismatch = 4,
  kInternal = 5,
};

struct Hello {
  std::uint8_t version = kProtocolVersion;
};
struct Identify {
  std::uint8_t version = kProtocolVersion;
  std::uint16_t fw_major = 0, fw_minor = 0, fw_patch = 0;
  std::uint32_t capabilities = 0;
  std::uint32_t max_rate_mhz = 0;  // millihertz
  std::uint16_t max_markers = 0;
  std::string model;   // <= 64 bytes
  std::string serial;  // <= 64 bytes
};
struct SetRate {
  std::uint32_t rate_mhz = 0;  // millihertz, so 119.88 Hz is exact
};
struct Start {};
struct Stop {};
struct SetTrigger {
  TriggerMode mode = TriggerMode::kFreeRun;
};
struct TimeSync {
  std::uint64_t host_time_us = 0;  // host clock when sent
};
struct TimeSyncReply {
  std::uint64_t host_time_us = 0;  // echoed
  std::uint64_t hub_time_us = 0;   // hub clock when received
};
struct Ack {
  MsgType command = MsgType::kHello;
  std::uint16_t command_seq = 0;
};
struct ErrorReply {
  MsgType command = MsgType::kHello;
  std::uint16_t command_seq = 0;
  ErrorCode code = ErrorCode::kInternal;
  std::string message;  // <= 200 bytes
};
struct WireMarker {
  std::uint16_t id = 0;
  float x = 0, y = 0, z = 0;  // metres
  float residual = 0;         // < 0: occluded
  bool operator==(const WireMarker&) const = default;
  // Occluded in this frame: a negative residual, or any NaN/Inf among x, y, z and the residual
  // (hubs flag a lost marker that way too). The decoder keeps the bytes as they came (a packet
  // re-serializes to them); the host turns an occluded marker into an invalid one
  // (HubMarkerSource, to_stage_marker), never into a position.
  bool occluded() const;
};
struct MarkerPacket {
  std::uint32_t frame = 0;          // hub frame counter (wraps at 2^32)
  std::uint64_t hub_time_us = 0;    // hub clock at exposure
  std::uint32_t trigger_count = 0;  // sync edge counter, valid when kFlagTriggered
  std::uint8_t flags = 0;
  std::vector<WireMarker> markers;  // <= kMaxMarkers
  static constexpr std::uint8_t kFlagTriggered = 1;
};
struct Telemetry {
  std::int16_t temperature_centi_c = 0;
  std::uint8_t queue_fill_pct = 0;
  std::uint32_t dropped_frames = 0;  // hub-side drops since start (its queue overflowed)
  std::uint32_t uptime_s = 0;
};

using Message = std::variant<Hello, Identify, SetRate, Start, Stop, SetTrigger, TimeSync,
                             TimeSyncReply, Ack, ErrorReply, MarkerPacket, Telemetry>;

MsgType type_of(const Message& m);
const char* to_string(MsgType t);

struct Packet {
  std::uint16_t seq = 0;  // per-direction packet counter (commands are acked by it)
  Message message;
};

// CRC-32/ISO-HDLC (poly 0xEDB88320 reflected, init/xorout 0xFFFFFFFF): crc32("123456789") ==
// 0xCBF43926.
std::uint32_t crc32(std::span<const std::uint8_t> data);

// COBS (Cheshire & Baker 1999): output has no 0x00 bytes; no delimiter is appended.
std::vector<std::uint8_t> cobs_encode(std::span<const std::uint8_t> data);
// Returns nullopt when the input is not valid COBS (a zero byte, or a code past the end).
std::optional<std::vector<std::uint8_t>> cobs_decode(std::span<const std::uint8_t> data);

// header | payload | crc (before COBS). Throws std::length_error if a field exceeds its limit.
std::vector<std::uint8_t> serialize(const Packet& p);
// The bytes on the wire: COBS(serialize(p)) + 0x00.
std::vector<std::uint8_t> encode_frame(const Packet& p);

enum class DecodeError {
  kCobs,         // not valid COBS
  kTooShort,     // shorter than header + crc
  kOversize,     // frame longer than kMaxFrame (bytes discarded until the next delimiter)
  kCrc,          // checksum mismatch
  kVersion,      // unsupported protocol version
  kLength,       // header length disagrees with the frame
  kUnknownType,  // a message type this build does not know (skipped)
  kMalformed,    // payload does not match its type's layout
};
const char* to_string(DecodeError e);

struct ParseResult {
  std::optional<Packet> packet;
  DecodeError error = DecodeError::kMalformed;
  std::string message;  // set when !packet
};
// Parses one un-COBSed frame (header | payload | crc).
ParseResult parse(std::span<const std::uint8_t> raw);

// Incremental receiver: feed it whatever the transport returned; it splits on 0x00, decodes and
// reports each packet or error, and never holds more than kMaxFrame bytes.
class StreamDecoder {
 public:
  struct Stats {
    std::uint64_t bytes = 0;
    std::uint64_t packets = 0;
    std::uint64_t errors = 0;
    std::uint64_t crc_errors = 0;
    std::uint64_t cobs_errors = 0;
    std::uint64_t oversize = 0;
    std::uint64_t unknown = 0;
    std::uint64_t malformed = 0;  // kTooShort, kLength, kMalformed, kVersion
  };
  using PacketFn = std::function<void(Packet&&)>;
  // `offset` is the stream byte offset where the bad frame started (for the log).
  using ErrorFn =
      std::function<void(DecodeError, const std::string& message, std::uint64_t offset)>;

  void feed(std::span<const std::uint8_t> bytes, const PacketFn& on_packet,
            const ErrorFn& on_error);
  // Forgets a partial frame (after a reconnect the stream restarts).
  void reset();
  const Stats& stats() const { return stats_; }

 private:
  void finish_frame(const PacketFn& on_packet, const ErrorFn& on_error);
  std::vector<std::uint8_t> buffer_;
  bool discarding_ = false;
  std::uint64_t offset_ = 0;       // bytes seen so far
  std::uint64_t frame_start_ = 0;  // offset of the current frame's first byte
  Stats stats_;
};

}  // namespace toonstage::drivers::hub
