// libFuzzer target: the C3D parameter walk (core/motion/c3d.cpp, parse_parameters via
// parse_c3d). The input is a parameter section (its 4-byte header included: the processor byte
// picks the byte order); the target puts a fixed 512-byte header in front that places the
// section at block 2 and the data right after it, with no points and no frames, so every
// mutation lands in the walk (entries, "next" offsets, dimensions, descriptions, the ROTATION
// group's parameters) instead of in the header.
// Properties: rejected only with a ParseError naming the input; the walk moves forward (entry
// offsets strictly increase, all inside the section); what it stores is bounded by the section
// (numbers plus string characters <= section bytes); labels match the counts they describe.
// scripts/fuzz.sh runs it with a small -rss_limit_mb: the walk must never allocate more than a
// small multiple of its input.
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "core/common/error.hpp"
#include "core/motion/c3d.hpp"
#include "tests/fuzz/fuzz_target.hpp"

TOONSTAGE_FUZZ_TARGET(c3d_params) {
  using toonstage::fuzz::check;
  constexpr std::size_t kBlock = 512;
  // 128 blocks at most: the header's data block is 16 bits, the fuzzer's inputs are small.
  if (size < 4 || size > 127 * kBlock) return 0;
  const std::size_t blocks = (size + kBlock - 1) / kBlock;
  std::vector<std::uint8_t> file((1 + blocks) * kBlock, 0);
  const bool big = data[3] == 86;  // MIPS: the header's words are big-endian too
  auto put16 = [&](std::size_t at, unsigned v) {
    file[at + (big ? 1 : 0)] = static_cast<std::uint8_t>(v & 0xff);
    file[at + (big ? 0 : 1)] = static_cast<std::uint8_t>(v >> 8);
  };
  file[0] = 2;
  file[1] = 0x50;
  put16(6, 1);                                   // first frame 1, last frame 0: no frames
  put16(16, static_cast<unsigned>(2 + blocks));  // data block: right after the section
  std::memcpy(file.data() + kBlock, data, size);
  const std::uint64_t section_end = (1 + blocks) * kBlock;

  toonstage::motion::C3dReadOptions header_only;
  header_only.read_points = false;
  toonstage::motion::C3dFile c;
  try {
    c = toonstage::motion::parse_c3d(file, "fuzz.c3d", header_only);
  } catch (const toonstage::ParseError& e) {
    toonstage::fuzz::check_located(e.what(), "fuzz.c3d");
    return 0;
  }
  std::uint64_t stored = 0;
  std::uint64_t previous = kBlock + 3;  // the first entry is at kBlock + 4 or later
  for (const auto& p : c.parameters) {
    check(p.offset > previous, "the walk went backwards or stood still");
    check(p.offset < section_end, "parameter past the section");
    previous = p.offset;
    stored += p.numbers.size();
    for (const auto& s : p.strings) stored += s.size();
    check(p.type == -1 || p.type == 1 || p.type == 2 || p.type == 4, "bad type accepted");
  }
  check(stored <= section_end - kBlock, "the walk stored more than the section holds");
  check(c.point_count() == 0 && c.frame_count() == 0, "points or frames from no data");
  check(static_cast<int>(c.rotation_labels.size()) == c.rotation_count(), "rotation labels");
  check(c.rotation_frame_count() == 0, "rotation frames from no frames");
  return 0;
}
