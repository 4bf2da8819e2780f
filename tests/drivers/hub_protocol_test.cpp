// The hub wire codec: CRC and COBS reference values, message round trips, the stream decoder's
// resynchronisation and bounds, and the golden capture in fixtures/.
#include "drivers/markers/hub/hub_protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include "drivers/markers/hub/hub_source.hpp"
#include "tests/support/test_data.hpp"

namespace toonstage::drivers::hub {
namespace {

std::vector<std::uint8_t> bytes(std::string_view s) {
  return {s.begin(), s.end()};
}

TEST(HubCrc, MatchesTheCheckValueOfCrc32IsoHdlc) {
  EXPECT_EQ(crc32(bytes("123456789")), 0xCBF43926u);
  EXPECT_EQ(crc32({}), 0u);
}

TEST(HubCobs, EncodesTheReferenceExamples) {
  // Examples from Cheshire & Baker / Wikipedia's COBS page.
  EXPECT_EQ(cobs_encode(std::vector<std::uint8_t>{0x00}), (std::vector<std::uint8_t>{1, 1}));
  EXPECT_EQ(cobs_encode(std::vector<std::uint8_t>{0x00, 0x00}),
            (std::vector<std::uint8_t>{1, 1, 1}));
  EXPECT_EQ(cobs_encode(std::vector<std::uint8_t>{0x11, 0x22, 0x00, 0x33}),
            (std::vector<std::uint8_t>{3, 0x11, 0x22, 2, 0x33}));
  EXPECT_EQ(cobs_encode(std::vector<std::uint8_t>{0x11, 0x00, 0x00, 0x00}),
            (std::vector<std::uint8_t>{2, 0x11, 1, 1, 1}));
}

TEST(HubCobs, RoundTripsEveryLengthAroundTheBlockBoundary) {
  for (std::size_t n : {0u, 1u, 253u, 254u, 255u, 256u, 508u, 509u, 1000u}) {
    for (int zeros : {0, 1, 2}) {
      std::vector<std::uint8_t> data(n);
      for (std::size_t i = 0; i < n; ++i)
        data[i] = static_cast<std::uint8_t>(zeros == 0 ? 1 + i % 255 : (i % (zeros * 7) ? i : 0));
      const auto enc = cobs_encode(data);
      for (auto b : enc) ASSERT_NE(b, 0);
      const auto dec = cobs_decode(enc);
      ASSERT_TRUE(dec) << n;
      EXPECT_EQ(*dec, data) << "n=" << n << " zeros=" << zeros;
    }
  }
}

TEST(HubCobs, RejectsInvalidInput) {
  EXPECT_FALSE(cobs_decode(std::vector<std::uint8_t>{5, 1, 2}));  // code past the end
  EXPECT_FALSE(cobs_decode(std::vector<std::uint8_t>{3, 0, 2}));  // zero inside
  EXPECT_FALSE(cobs_decode(std::vector<std::uint8_t>{0}));
}

std::vector<Packet> sample_packets() {
  std::vector<Packet> v;
  Identify id;
  id.fw_major = 2;
  id.fw_minor = 3;
  id.fw_patch = 4;
  id.capabilities = kCapExternalTrigger | kCapTimeSync;
  id.max_rate_mhz = 480000;
  id.max_markers = 128;
  id.model = "Hub-M8";
  id.serial = "SN-0042";
  v.push_back({0, id});
  v.push_back({1, Ack{MsgType::kSetRate, 7}});
  MarkerPacket mp;
  mp.frame = 0xFFFFFFFEu;
  mp.hub_time_us = 1234567890123ull;
  mp.trigger_count = 99;
  mp.flags = MarkerPacket::kFlagTriggered;
  mp.markers = {{0, 0.0f, 1.0f, -2.5f, 0.001f}, {65535, 1e-3f, 0.0f, 1e6f, -1.0f}};
  v.push_back({2, mp});
  mp.markers.clear();
  v.push_back({3, mp});
  v.push_back({4, Telemetry{-1250, 87, 3, 86400}});
  v.push_back({5, TimeSyncReply{111, 222}});
  v.push_back({6, ErrorReply{MsgType::kSetRate, 8, ErrorCode::kBadArgument, "rate 0 Hz"}});
  v.push_back({7, Hello{}});
  v.push_back({8, SetRate{119880}});
  v.push_back({9, Start{}});
  v.push_back({10, Stop{}});
  v.push_back({11, SetTrigger{TriggerMode::kExternal}});
  v.push_back({12, TimeSync{0xFFFFFFFFFFFFFFFFull}});
  return v;
}

std::string dump(const Packet& p) {
  std::ostringstream o;
  o << "seq=" << p.seq << " " << to_string(type_of(p.message));
  std::visit(
      [&](const auto& m) {
        using T = std::decay_t<decltype(m)>;
        char buf[160];
        if constexpr (std::is_same_v<T, Identify>) {
          o << " v" << int(m.version) << " fw=" << m.fw_major << "." << m.fw_minor << "."
            << m.fw_patch << " caps=" << m.capabilities << " max_rate_mhz=" << m.max_rate_mhz
            << " max_markers=" << m.max_markers << " model=" << m.model << " serial=" << m.serial;
        } else if constexpr (std::is_same_v<T, Ack>) {
          o << " " << to_string(m.command) << " seq=" << m.command_seq;
        } else if constexpr (std::is_same_v<T, ErrorReply>) {
          o << " " << to_string(m.command) << " seq=" << m.command_seq << " code=" << int(m.code)
            << " '" << m.message << "'";
        } else if constexpr (std::is_same_v<T, MarkerPacket>) {
          o << " frame=" << m.frame << " t=" << m.hub_time_us << " trigger=" << m.trigger_count
            << " flags=" << int(m.flags) << " n=" << m.markers.size();
          for (const auto& k : m.markers) {
            std::snprintf(buf, sizeof buf, "\n  id=%u %.9g %.9g %.9g r=%.9g", k.id, k.x, k.y, k.z,
                          k.residual);
            o << buf;
          }
        } else if constexpr (std::is_same_v<T, Telemetry>) {
          o << " temp=" << m.temperature_centi_c << " fill=" << int(m.queue_fill_pct)
            << " drops=" << m.dropped_frames << " up=" << m.uptime_s;
        } else if constexpr (std::is_same_v<T, TimeSyncReply>) {
          o << " host=" << m.host_time_us << " hub=" << m.hub_time_us;
        } else if constexpr (std::is_same_v<T, SetRate>) {
          o << " mhz=" << m.rate_mhz;
        } else if constexpr (std::is_same_v<T, SetTrigger>) {
          o << " mode=" << int(m.mode);
        } else if constexpr (std::is_same_v<T, TimeSync>) {
          o << " host=" << m.host_time_us;
        } else if constexpr (std::is_same_v<T, Hello>) {
          o << " v" << int(m.version);
        }
      },
      p.message);
  return o.str();
}

TEST(HubCodec, EveryMessageRoundTrips) {
  for (const auto& p : sample_packets()) {
    const auto raw = serialize(p);
    auto r = parse(raw);
    ASSERT_TRUE(r.packet) << to_string(r.error) << ": " << r.message;
    EXPECT_EQ(dump(*r.packet), dump(p));
    const auto frame = encode_frame(p);
    EXPECT_EQ(frame.back(), 0);
    for (std::size_t i = 0; i + 1 < frame.size(); ++i) ASSERT_NE(frame[i], 0);
  }
}

TEST(HubCodec, RejectsWhatDoesNotMatchTheLayout) {
  auto raw = serialize({1, Ack{MsgType::kStart, 3}});
  auto bad = raw;
  bad[7] ^= 0x40;  // payload bit
  EXPECT_EQ(parse(bad).error, DecodeError::kCrc);
  EXPECT_EQ(parse(std::span(raw).first(5)).error, DecodeError::kTooShort);

  auto refresh = [](std::vector<std::uint8_t> v) {  // recompute the CRC after an edit
    v.resize(v.size() - 4);
    const auto c = crc32(v);
    for (int i = 0; i < 4; ++i) v.push_back(static_cast<std::uint8_t>(c >> (8 * i)));
    return v;
  };
  bad = raw;
  bad[0] = 2;
  EXPECT_EQ(parse(refresh(bad)).error, DecodeError::kVersion);
  bad = raw;
  bad[4] = 9;
  EXPECT_EQ(parse(refresh(bad)).error, DecodeError::kLength);
  bad = raw;
  bad[1] = 0x42;
  EXPECT_EQ(parse(refresh(bad)).error, DecodeError::kUnknownType);

  // A marker count that promises more than the payload holds is refused before allocating.
  MarkerPacket mp;
  mp.markers.resize(2);
  auto m = serialize({1, mp});
  m[kHeaderSize + 17] = 0xFF;  // count low byte
  m[kHeaderSize + 18] = 0xFF;
  EXPECT_EQ(parse(refresh(m)).error, DecodeError::kMalformed);
  // A string length past the payload.
  auto e = serialize({1, ErrorReply{MsgType::kStart, 1, ErrorCode::kInternal, "x"}});
  e[kHeaderSize + 4] = 200;
  EXPECT_EQ(parse(refresh(e)).error, DecodeError::kMalformed);
}

TEST(HubCodec, SerializeRefusesOversizedFields) {
  MarkerPacket mp;
  mp.markers.resize(kMaxMarkers + 1);
  EXPECT_THROW(serialize({0, mp}), std::length_error);
  mp.markers.resize(kMaxMarkers);
  EXPECT_NO_THROW(serialize({0, mp}));
  Identify id;
  id.model = std::string(65, 'x');
  EXPECT_THROW(serialize({0, id}), std::length_error);
}

TEST(HubStreamDecoder, ResynchronisesAfterGarbageAndSplitsAnywhere) {
  std::vector<std::uint8_t> stream = {0x13, 0x37, 0x00};  // garbage, then a delimiter
  const auto packets = sample_packets();
  for (const auto& p : packets) {
    auto f = encode_frame(p);
    stream.insert(stream.end(), f.begin(), f.end());
    stream.push_back(0);  // idle delimiters are ignored
  }
  for (std::size_t chunk : {1u, 2u, 7u, 64u, 100000u}) {
    StreamDecoder d;
    std::vector<std::string> got;
    int errors = 0;
    for (std::size_t i = 0; i < stream.size(); i += chunk)
      d.feed(
          std::span(stream).subspan(i, std::min(chunk, stream.size() - i)),
          [&](Packet&& p) { got.push_back(dump(p)); },
          [&](DecodeError, const std::string&, std::uint64_t offset) {
            ++errors;
            EXPECT_EQ(offset, 0u);
          });
    ASSERT_EQ(got.size(), packets.size()) << "chunk " << chunk;
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], dump(packets[i]));
    EXPECT_EQ(errors, 1);
    EXPECT_EQ(d.stats().packets, packets.size());
  }
}

TEST(HubStreamDecoder, BoundsMemoryOnAnEndlessFrame) {
  StreamDecoder d;
  std::vector<std::uint8_t> junk(3 * kMaxFrame, 0x55);
  int oversize = 0;
  d.feed(
      junk, [](Packet&&) { FAIL(); },
      [&](DecodeError e, const std::string&, std::uint64_t) {
        oversize += e == DecodeError::kOversize;
      });
  EXPECT_EQ(oversize, 0);  // not finished yet
  auto good = encode_frame({5, Start{}});
  std::vector<std::uint8_t> tail = {0};
  tail.insert(tail.end(), good.begin(), good.end());
  int packets = 0;
  d.feed(
      tail, [&](Packet&&) { ++packets; },
      [&](DecodeError e, const std::string&, std::uint64_t) {
        oversize += e == DecodeError::kOversize;
      });
  EXPECT_EQ(oversize, 1);
  EXPECT_EQ(packets, 1);
}

// The golden capture: a hub stream (hex) and its decoded text. A change to either needs a
// reason in the commit. Regenerate with TOONSTAGE_UPDATE_GOLDEN=1.
std::vector<std::uint8_t> golden_stream() {
  std::vector<std::uint8_t> s;
  const auto packets = sample_packets();
  for (std::size_t i = 0; i < 7; ++i) {  // the hub -> host messages
    auto f = encode_frame(packets[i]);
    if (i == 3) {  // a corrupted copy of packet 3 first, as a line error would leave it
      auto raw = serialize(packets[i]);
      raw[kHeaderSize + 2] ^= 0x10;
      auto c = cobs_encode(raw);
      s.insert(s.end(), c.begin(), c.end());
      s.push_back(0);
    }
    s.insert(s.end(), f.begin(), f.end());
  }
  return s;
}

std::string decode_to_text(std::span<const std::uint8_t> stream) {
  std::ostringstream o;
  StreamDecoder d;
  d.feed(
      stream, [&](Packet&& p) { o << dump(p) << "\n"; },
      [&](DecodeError e, const std::string& msg, std::uint64_t off) {
        o << "error at byte " << off << ": " << to_string(e) << " (" << msg << ")\n";
      });
  return o.str();
}

std::string to_hex(std::span<const std::uint8_t> b) {
  std::string s;
  char buf[4];
  for (std::size_t i = 0; i < b.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%02x", b[i]);
    s += buf;
    s += (i % 32 == 31) ? "\n" : " ";
  }
  if (!s.empty() && s.back() == ' ') s.back() = '\n';
  return s;
}

std::vector<std::uint8_t> from_hex(const std::string& text) {
  std::vector<std::uint8_t> out;
  std::istringstream in(text);
  std::string tok;
  while (in >> tok) out.push_back(static_cast<std::uint8_t>(std::stoul(tok, nullptr, 16)));
  return out;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(HubGolden, StreamDecodesToTheRecordedFrames) {
  const auto dir = test::source_dir() / "tests/drivers/fixtures";
  const auto stream = golden_stream();
  if (std::getenv("TOONSTAGE_UPDATE_GOLDEN")) {
    std::ofstream(dir / "hub_stream.hex") << to_hex(stream);
    std::ofstream(dir / "hub_stream.decoded.txt") << decode_to_text(stream);
  }
  const auto recorded = from_hex(slurp(dir / "hub_stream.hex"));
  ASSERT_FALSE(recorded.empty()) << "missing fixture " << dir / "hub_stream.hex";
  // The encoder still produces the recorded bytes ...
  EXPECT_EQ(to_hex(stream), to_hex(recorded));
  // ... and the decoder still reads them as recorded.
  EXPECT_EQ(decode_to_text(recorded), slurp(dir / "hub_stream.decoded.txt"));
}

TEST(HubCodec, NonFiniteMarkersAreOcclusionsNotPositions) {
  // A hub that loses a marker may send NaN or Inf for it. The codec carries the bytes as they
  // are; at the driver seam the marker is invalid and at the origin: nothing non-finite reaches
  // a pose, SSE or OSC.
  constexpr float nan = std::numeric_limits<float>::quiet_NaN();
  constexpr float inf = std::numeric_limits<float>::infinity();
  MarkerPacket mp;
  mp.frame = 7;
  mp.markers = {{1, 0.5f, 1.0f, 1.5f, 0.002f},  // seen
                {2, nan, 1.0f, 1.5f, 0.001f},  {3, 0.5f, inf, 1.5f, 0.0f},
                {4, 0.5f, 1.0f, -inf, 0.0f},   {5, 0.5f, 1.0f, 1.5f, nan},
                {6, 0.5f, 1.0f, 1.5f, inf},    {7, 0.5f, 1.0f, 1.5f, -1.0f},  // occluded
                {8, nan, nan, nan, nan}};
  const auto raw = serialize({9, mp});
  const auto r = parse(raw);
  ASSERT_TRUE(r.packet) << r.message;
  EXPECT_EQ(serialize(*r.packet), raw);  // decoding keeps the bytes
  const auto& got = std::get<MarkerPacket>(r.packet->message).markers;
  ASSERT_EQ(got.size(), 8u);
  for (const auto& w : got) {
    SCOPED_TRACE("marker " + std::to_string(w.id));
    const stage::Marker m = to_stage_marker(w);
    EXPECT_EQ(m.id, w.id);
    EXPECT_TRUE(m.position.allFinite());
    EXPECT_TRUE(std::isfinite(m.residual));
    if (w.id == 1) {
      EXPECT_FALSE(w.occluded());
      EXPECT_TRUE(m.valid());
      EXPECT_EQ(m.position, Eigen::Vector3f(0.5f, 1.0f, 1.5f));
      EXPECT_EQ(m.residual, 0.002f);
    } else {
      EXPECT_TRUE(w.occluded());
      EXPECT_FALSE(m.valid());
      EXPECT_LT(m.residual, 0.0f);
    }
  }
  EXPECT_EQ(to_stage_marker(got[1]).position, Eigen::Vector3f::Zero());
  EXPECT_EQ(to_stage_marker(got[6]).position, Eigen::Vector3f(0.5f, 1.0f, 1.5f));  // as before
}

}  // namespace
}  // namespace toonstage::drivers::hub
