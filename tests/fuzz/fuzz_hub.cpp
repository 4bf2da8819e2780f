// libFuzzer target: the marker hub wire decoder (drivers/markers/hub/hub_protocol.hpp).
// The first input byte picks what the rest is:
//   even: raw bytes from the transport, fed to a StreamDecoder in chunks whose sizes the input
//         also picks (framing, COBS, resynchronisation, the kMaxFrame bound);
//   odd:  an un-COBSed frame body (header | payload) that gets its CRC appended here, so the
//         fuzzer reaches the payload layouts past the checksum; parsed directly and also sent
//         through COBS + the stream decoder.
// Properties: decoding never throws; a decoded packet serializes back to exactly the bytes it
// came from; COBS round-trips; the stream decoder reports every frame as a packet or an error
// at an offset inside what it was fed.
#include <algorithm>
#include <span>
#include <vector>

#include "drivers/markers/hub/hub_protocol.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

namespace hub = toonstage::drivers::hub;
using toonstage::fuzz::check;

void check_packet_bytes(const hub::Packet& p, std::span<const std::uint8_t> raw) {
  const std::vector<std::uint8_t> again = hub::serialize(p);
  check(std::equal(again.begin(), again.end(), raw.begin(), raw.end()),
        "decoded packet does not serialize back to its bytes");
}

void feed_stream(std::span<const std::uint8_t> stream, std::span<const std::uint8_t> chunking) {
  hub::StreamDecoder dec;
  std::uint64_t fed = 0;
  std::size_t pos = 0, k = 0;
  while (pos < stream.size()) {
    std::size_t n = chunking.empty() ? stream.size() : 1 + chunking[k++ % chunking.size()];
    n = std::min(n, stream.size() - pos);
    fed += n;
    dec.feed(
        stream.subspan(pos, n),
        [&](hub::Packet&& p) {
          // Must be encodable again (the emulator and the host use the same codec).
          (void)hub::encode_frame(p);
        },
        [&](hub::DecodeError, const std::string&, std::uint64_t offset) {
          check(offset <= fed, "error offset past the bytes fed");
        });
    pos += n;
  }
  const auto& s = dec.stats();
  check(s.bytes == stream.size(), "byte count");
  check(s.errors == s.crc_errors + s.cobs_errors + s.oversize + s.unknown + s.malformed,
        "error counters do not add up");
}

}  // namespace

TOONSTAGE_FUZZ_TARGET(hub) {
  if (size == 0) return 0;
  const std::span<const std::uint8_t> in(data + 1, size - 1);
  if ((data[0] & 1) == 0) {
    // Chunk sizes come from the first few bytes of the stream itself (cheap and deterministic).
    feed_stream(in, in.first(std::min<std::size_t>(in.size(), 8)));
    return 0;
  }
  std::vector<std::uint8_t> frame(in.begin(), in.end());
  const std::uint32_t crc = hub::crc32(frame);
  for (int i = 0; i < 4; ++i) frame.push_back(static_cast<std::uint8_t>(crc >> (8 * i)));
  const hub::ParseResult res = hub::parse(frame);
  if (res.packet) {
    check_packet_bytes(*res.packet, frame);
  } else {
    check(!res.message.empty(), "rejected without a message");
  }
  const std::vector<std::uint8_t> cobs = hub::cobs_encode(frame);
  check(std::find(cobs.begin(), cobs.end(), 0) == cobs.end(), "COBS output contains 0x00");
  const auto back = hub::cobs_decode(cobs);
  check(back && *back == frame, "COBS does not round-trip");
  std::vector<std::uint8_t> wire = cobs;
  wire.push_back(0);
  hub::StreamDecoder dec;
  std::size_t packets = 0, errors = 0;
  dec.feed(
      wire, [&](hub::Packet&&) { ++packets; },
      [&](hub::DecodeError, const std::string&, std::uint64_t) { ++errors; });
  check(packets + errors == 1, "one frame must give one packet or one error");
  if (cobs.size() <= hub::kMaxFrame) {
    check((packets == 1) == res.packet.has_value(), "stream decoder and parse() disagree");
  } else {
    check(dec.stats().oversize == 1, "a frame over kMaxFrame was not reported as oversize");
  }
  return 0;
}
