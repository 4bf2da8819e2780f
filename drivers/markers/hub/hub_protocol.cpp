#include "drivers/markers/hub/hub_protocol.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <type_traits>

namespace toonstage::drivers::hub {

bool WireMarker::occluded() const {
  return !(residual >= 0.0f) || !std::isfinite(residual) || !std::isfinite(x) ||
         !std::isfinite(y) || !std::isfinite(z);
}
namespace {

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

constexpr std::size_t kMaxText = 200;

// Little-endian writer.
class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>& out) : out_(out) {}
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) { put(v, 2); }
  void u32(std::uint32_t v) { put(v, 4); }
  void u64(std::uint64_t v) { put(v, 8); }
  void i16(std::int16_t v) { u16(static_cast<std::uint16_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void text(const std::string& s, std::size_t limit) {
    if (s.size() > limit) throw std::length_error("hub protocol: string longer than limit");
    u8(static_cast<std::uint8_t>(s.size()));
    out_.insert(out_.end(), s.begin(), s.end());
  }

 private:
  void put(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t>& out_;
};

// Little-endian reader that refuses to read past the end (sets failed instead).
class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  bool failed() const { return failed_; }
  bool at_end() const { return pos_ == in_.size(); }
  std::size_t remaining() const { return in_.size() - pos_; }
  std::uint8_t u8() { return static_cast<std::uint8_t>(get(1)); }
  std::uint16_t u16() { return static_cast<std::uint16_t>(get(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(get(4)); }
  std::uint64_t u64() { return get(8); }
  std::int16_t i16() { return static_cast<std::int16_t>(u16()); }
  float f32() { return std::bit_cast<float>(u32()); }
  std::string text(std::size_t limit) {
    const std::size_t n = u8();
    if (n > limit || n > remaining()) {
      failed_ = true;
      return {};
    }
    std::string s(reinterpret_cast<const char*>(in_.data() + pos_), n);
    pos_ += n;
    return s;
  }

 private:
  std::uint64_t get(int n) {
    if (failed_ || remaining() < static_cast<std::size_t>(n)) {
      failed_ = true;
      return 0;
    }
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(in_[pos_ + i]) << (8 * i);
    pos_ += static_cast<std::size_t>(n);
    return v;
  }
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
  bool failed_ = false;
};

bool known_command(std::uint8_t t) {
  switch (static_cast<MsgType>(t)) {
    case MsgType::kHello:
    case MsgType::kSetRate:
    case MsgType::kStart:
    case MsgType::kStop:
    case MsgType::kSetTrigger:
    case MsgType::kTimeSync:
    case MsgType::kAck:
    case MsgType::kIdentify:
    case MsgType::kTimeSyncReply:
    case MsgType::kMarkers:
    case MsgType::kTelemetry:
    case MsgType::kError: return true;
  }
  return false;
}

void write_payload(Writer& w, const Message& m) {
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, Hello>) {
          w.u8(v.version);
        } else if constexpr (std::is_same_v<T, Identify>) {
          w.u8(v.version);
          w.u16(v.fw_major);
          w.u16(v.fw_minor);
          w.u16(v.fw_patch);
          w.u32(v.capabilities);
          w.u32(v.max_rate_mhz);
          w.u16(v.max_markers);
          w.text(v.model, 64);
          w.text(v.serial, 64);
        } else if constexpr (std::is_same_v<T, SetRate>) {
          w.u32(v.rate_mhz);
        } else if constexpr (std::is_same_v<T, Start> || std::is_same_v<T, Stop>) {
        } else if constexpr (std::is_same_v<T, SetTrigger>) {
          w.u8(static_cast<std::uint8_t>(v.mode));
        } else if constexpr (std::is_same_v<T, TimeSync>) {
          w.u64(v.host_time_us);
        } else if constexpr (std::is_same_v<T, TimeSyncReply>) {
          w.u64(v.host_time_us);
          w.u64(v.hub_time_us);
        } else if constexpr (std::is_same_v<T, Ack>) {
          w.u8(static_cast<std::uint8_t>(v.command));
          w.u16(v.command_seq);
        } else if constexpr (std::is_same_v<T, ErrorReply>) {
          w.u8(static_cast<std::uint8_t>(v.command));
          w.u16(v.command_seq);
          w.u8(static_cast<std::uint8_t>(v.code));
          w.text(v.message, kMaxText);
        } else if constexpr (std::is_same_v<T, MarkerPacket>) {
          if (v.markers.size() > kMaxMarkers)
            throw std::length_error("hub protocol: too many markers in one packet");
          w.u32(v.frame);
          w.u64(v.hub_time_us);
          w.u32(v.trigger_count);
          w.u8(v.flags);
          w.u16(static_cast<std::uint16_t>(v.markers.size()));
          for (const auto& mk : v.markers) {
            w.u16(mk.id);
            w.f32(mk.x);
            w.f32(mk.y);
            w.f32(mk.z);
            w.f32(mk.residual);
          }
        } else if constexpr (std::is_same_v<T, Telemetry>) {
          w.i16(v.temperature_centi_c);
          w.u8(v.queue_fill_pct);
          w.u32(v.dropped_frames);
          w.u32(v.uptime_s);
        }
      },
      m);
}

std::optional<Message> read_payload(MsgType type, Reader& r) {
  Message m;
  switch (type) {
    case MsgType::kHello: m = Hello{r.u8()}; break;
    case MsgType::kIdentify: {
      Identify v;
      v.version = r.u8();
      v.fw_major = r.u16();
      v.fw_minor = r.u16();
      v.fw_patch = r.u16();
      v.capabilities = r.u32();
      v.max_rate_mhz = r.u32();
      v.max_markers = r.u16();
      v.model = r.text(64);
      v.serial = r.text(64);
      m = std::move(v);
      break;
    }
    case MsgType::kSetRate: m = SetRate{r.u32()}; break;
    case MsgType::kStart: m = Start{}; break;
    case MsgType::kStop: m = Stop{}; break;
    case MsgType::kSetTrigger: {
      const std::uint8_t mode = r.u8();
      if (mode > static_cast<std::uint8_t>(TriggerMode::kMaster)) return std::nullopt;
      m = SetTrigger{static_cast<TriggerMode>(mode)};
      break;
    }
    case MsgType::kTimeSync: m = TimeSync{r.u64()}; break;
    case MsgType::kTimeSyncReply: {
      TimeSyncReply v;
      v.host_time_us = r.u64();
      v.hub_time_us = r.u64();
      m = v;
      break;
    }
    case MsgType::kAck: {
      Ack v;
      v.command = static_cast<MsgType>(r.u8());
      v.command_seq = r.u16();
      m = v;
      break;
    }
    case MsgType::kError: {
      ErrorReply v;
      v.command = static_cast<MsgType>(r.u8());
      v.command_seq = r.u16();
      v.code = static_cast<ErrorCode>(r.u8());
      v.message = r.text(kMaxText);
      m = std::move(v);
      break;
    }
    case MsgType::kMarkers: {
      MarkerPacket v;
      v.frame = r.u32();
      v.hub_time_us = r.u64();
      v.trigger_count = r.u32();
      v.flags = r.u8();
      const std::size_t n = r.u16();
      // The count must agree with the bytes present before anything is allocated.
      if (r.failed() || n > kMaxMarkers || r.remaining() != n * kMarkerWireSize)
        return std::nullopt;
      v.markers.resize(n);
      for (auto& mk : v.markers) {
        mk.id = r.u16();
        mk.x = r.f32();
        mk.y = r.f32();
        mk.z = r.f32();
        mk.residual = r.f32();
      }
      m = std::move(v);
      break;
    }
    case MsgType::kTelemetry: {
      Telemetry v;
      v.temperature_centi_c = r.i16();
      v.queue_fill_pct = r.u8();
      v.dropped_frames = r.u32();
      v.uptime_s = r.u32();
      m = v;
      break;
    }
  }
  if (r.failed() || !r.at_end()) return std::nullopt;
  return m;
}

}  // namespace

MsgType type_of(const Message& m) {
  static constexpr MsgType kTypes[] = {
      MsgType::kHello, MsgType::kIdentify,   MsgType::kSetRate,  MsgType::kStart,
      MsgType::kStop,  MsgType::kSetTrigger, MsgType::kTimeSync, MsgType::kTimeSyncReply,
      MsgType::kAck,   MsgType::kError,      MsgType::kMarkers,  MsgType::kTelemetry};
  return kTypes[m.index()];
}

const char* to_string(MsgType t) {
  switch (t) {
    case MsgType::kHello: return "Hello";
    case MsgType::kSetRate: return "SetRate";
    case MsgType::kStart: return "Start";
    case MsgType::kStop: return "Stop";
    case MsgType::kSetTrigger: return "SetTrigger";
    case MsgType::kTimeSync: return "TimeSync";
    case MsgType::kAck: return "Ack";
    case MsgType::kIdentify: return "Identify";
    case MsgType::kTimeSyncReply: return "TimeSyncReply";
    case MsgType::kMarkers: return "Markers";
    case MsgType::kTelemetry: return "Telemetry";
    case MsgType::kError: return "Error";
  }
  return "unknown";
}

const char* to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kCobs: return "bad COBS framing";
    case DecodeError::kTooShort: return "frame too short";
    case DecodeError::kOversize: return "frame too long";
    case DecodeError::kCrc: return "CRC mismatch";
    case DecodeError::kVersion: return "unsupported protocol version";
    case DecodeError::kLength: return "length field disagrees with frame";
    case DecodeError::kUnknownType: return "unknown message type";
    case DecodeError::kMalformed: return "malformed payload";
  }
  return "unknown";
}

std::uint32_t crc32(std::span<const std::uint8_t> data) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t b : data) c = kCrcTable[(c ^ b) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::vector<std::uint8_t> cobs_encode(std::span<const std::uint8_t> data) {
  std::vector<std::uint8_t> out;
  out.reserve(data.size() + data.size() / 254 + 2);
  std::size_t code_pos = 0;
  out.push_back(0);  // placeholder for the first code byte
  std::uint8_t code = 1;
  for (std::uint8_t b : data) {
    if (b == 0) {
      out[code_pos] = code;
      code_pos = out.size();
      out.push_back(0);
      code = 1;
    } else {
      out.push_back(b);
      if (++code == 0xFF) {
        out[code_pos] = code;
        code_pos = out.size();
        out.push_back(0);
        code = 1;
      }
    }
  }
  out[code_pos] = code;
  return out;
}

std::optional<std::vector<std::uint8_t>> cobs_decode(std::span<const std::uint8_t> data) {
  std::vector<std::uint8_t> out;
  out.reserve(data.size());
  std::size_t i = 0;
  while (i < data.size()) {
    const std::uint8_t code = data[i];
    if (code == 0 || i + code > data.size()) return std::nullopt;
    for (std::size_t k = 1; k < code; ++k) {
      if (data[i + k] == 0) return std::nullopt;
      out.push_back(data[i + k]);
    }
    i += code;
    // A code below 0xFF implies a zero, except at the very end of the block.
    if (code < 0xFF && i < data.size()) out.push_back(0);
  }
  return out;
}

std::vector<std::uint8_t> serialize(const Packet& p) {
  std::vector<std::uint8_t> out;
  out.reserve(64);
  Writer w(out);
  w.u8(kProtocolVersion);
  w.u8(static_cast<std::uint8_t>(type_of(p.message)));
  w.u16(p.seq);
  w.u16(0);  // length, patched below
  write_payload(w, p.message);
  const std::size_t len = out.size() - kHeaderSize;
  if (len > kMaxPayload) throw std::length_error("hub protocol: payload exceeds kMaxPayload");
  out[4] = static_cast<std::uint8_t>(len);
  out[5] = static_cast<std::uint8_t>(len >> 8);
  w.u32(crc32(out));
  return out;
}

std::vector<std::uint8_t> encode_frame(const Packet& p) {
  auto out = cobs_encode(serialize(p));
  out.push_back(0);
  return out;
}

ParseResult parse(std::span<const std::uint8_t> raw) {
  ParseResult res;
  auto fail = [&](DecodeError e, std::string msg) {
    res.error = e;
    res.message = std::move(msg);
    return res;
  };
  if (raw.size() < kHeaderSize + kCrcSize)
    return fail(DecodeError::kTooShort, std::to_string(raw.size()) + " bytes");
  const std::size_t body = raw.size() - kCrcSize;
  std::uint32_t wire_crc = 0;
  for (int i = 0; i < 4; ++i) wire_crc |= static_cast<std::uint32_t>(raw[body + i]) << (8 * i);
  const std::uint32_t crc = crc32(raw.first(body));
  if (crc != wire_crc) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "crc 0x%08x, expected 0x%08x", crc, wire_crc);
    return fail(DecodeError::kCrc, buf);
  }
  Reader hdr(raw.first(kHeaderSize));
  const std::uint8_t version = hdr.u8();
  const std::uint8_t type = hdr.u8();
  const std::uint16_t seq = hdr.u16();
  const std::uint16_t len = hdr.u16();
  if (version != kProtocolVersion)
    return fail(DecodeError::kVersion, "version " + std::to_string(version) +
                                           ", this host speaks " +
                                           std::to_string(kProtocolVersion));
  if (len != body - kHeaderSize)
    return fail(DecodeError::kLength, "length field " + std::to_string(len) + ", payload " +
                                          std::to_string(body - kHeaderSize));
  if (!known_command(type)) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "type 0x%02x", type);
    return fail(DecodeError::kUnknownType, buf);
  }
  Reader r(raw.subspan(kHeaderSize, len));
  auto msg = read_payload(static_cast<MsgType>(type), r);
  if (!msg)
    return fail(DecodeError::kMalformed, std::string(to_string(static_cast<MsgType>(type))) +
                                             " payload of " + std::to_string(len) + " bytes");
  res.packet = Packet{seq, std::move(*msg)};
  return res;
}

void StreamDecoder::reset() {
  buffer_.clear();
  discarding_ = false;
  frame_start_ = offset_;
}

void StreamDecoder::finish_frame(const PacketFn& on_packet, const ErrorFn& on_error) {
  auto report = [&](DecodeError e, const std::string& msg) {
    ++stats_.errors;
    switch (e) {
      case DecodeError::kCrc: ++stats_.crc_errors; break;
      case DecodeError::kCobs: ++stats_.cobs_errors; break;
      case DecodeError::kOversize: ++stats_.oversize; break;
      case DecodeError::kUnknownType: ++stats_.unknown; break;
      default: ++stats_.malformed; break;
    }
    if (on_error) on_error(e, msg, frame_start_);
  };
  if (discarding_) {
    report(DecodeError::kOversize, "more than " + std::to_string(kMaxFrame) + " bytes");
  } else if (!buffer_.empty()) {
    auto raw = cobs_decode(buffer_);
    if (!raw) {
      report(DecodeError::kCobs, std::to_string(buffer_.size()) + " bytes");
    } else {
      auto res = parse(*raw);
      if (res.packet) {
        ++stats_.packets;
        if (on_packet) on_packet(std::move(*res.packet));
      } else {
        report(res.error, res.message);
      }
    }
  }
  // Empty frames (two delimiters in a row) are idle fill: ignored.
  buffer_.clear();
  discarding_ = false;
}

void StreamDecoder::feed(std::span<const std::uint8_t> bytes, const PacketFn& on_packet,
                         const ErrorFn& on_error) {
  for (std::uint8_t b : bytes) {
    ++stats_.bytes;
    ++offset_;
    if (b == 0) {
      finish_frame(on_packet, on_error);
      frame_start_ = offset_;
      continue;
    }
    if (discarding_) continue;
    if (buffer_.size() >= kMaxFrame) {
      discarding_ = true;  // bounded memory: drop the rest of this frame
      buffer_.clear();
      continue;
    }
    buffer_.push_back(b);
  }
}

}  // namespace toonstage::drivers::hub
