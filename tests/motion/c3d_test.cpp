#include "core/motion/c3d.hpp"

#include "core/common/error.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

// A tiny independent C3D encoder for the tests: any processor, int or float storage.
struct Encoder {
  C3dProcessor proc;
  std::vector<std::uint8_t> out;

  void u8(int v) { out.push_back(static_cast<std::uint8_t>(v)); }
  void u16(int v) {
    const auto u = static_cast<std::uint16_t>(v);
    if (proc == C3dProcessor::kMips) {
      u8(u >> 8);
      u8(u & 0xff);
    } else {
      u8(u & 0xff);
      u8(u >> 8);
    }
  }
  void f32(float f) {
    if (proc == C3dProcessor::kDec) {
      const auto u = std::bit_cast<std::uint32_t>(f * 4.0f);
      u8((u >> 16) & 0xff);
      u8(u >> 24);
      u8(u & 0xff);
      u8((u >> 8) & 0xff);
      return;
    }
    const auto u = std::bit_cast<std::uint32_t>(f);
    if (proc == C3dProcessor::kMips) {
      for (int i = 3; i >= 0; --i) u8((u >> (8 * i)) & 0xff);
    } else {
      for (int i = 0; i < 4; ++i) u8((u >> (8 * i)) & 0xff);
    }
  }
  void pad() {
    while (out.size() % 512) u8(0);
  }
};

// Two markers "A" and "B", `frames` frames: A = (t, 2t, -3t)·0.5 mm, B invalid on odd frames.
std::vector<std::uint8_t> make_c3d(C3dProcessor proc, bool floats, int frames,
                                   int header_frames = -1, int analog = 0) {
  const float scale = floats ? -0.5f : 0.5f;
  Encoder e{proc, {}};
  // Header.
  e.u8(2);
  e.u8(0x50);
  e.u16(2);
  e.u16(analog);
  e.u16(1);
  e.u16(header_frames < 0 ? frames : header_frames);
  e.u16(0);
  e.f32(scale);
  e.u16(4);  // data block
  e.u16(analog);
  e.f32(60.0f);
  e.pad();
  // Parameters.
  e.u8(1);
  e.u8(0x50);
  e.u8(2);
  e.u8(static_cast<int>(proc));
  auto group = [&](int id, const std::string& n) {
    e.u8(static_cast<int>(n.size()));
    e.u8(-id);
    for (char c : n) e.u8(c);
    e.u16(3);
    e.u8(0);
  };
  auto param_head = [&](int id, const std::string& n, int type, std::vector<int> dims,
                        int data_bytes) {
    e.u8(static_cast<int>(n.size()));
    e.u8(id);
    for (char c : n) e.u8(c);
    e.u16(static_cast<int>(2 + 2 + dims.size() + static_cast<std::size_t>(data_bytes) + 1));
    e.u8(type);
    e.u8(static_cast<int>(dims.size()));
    for (int d : dims) e.u8(d);
  };
  group(1, "POINT");
  param_head(1, "USED", 2, {}, 2);
  e.u16(2);
  e.u8(0);
  param_head(1, "SCALE", 4, {}, 4);
  e.f32(scale);
  e.u8(0);
  param_head(1, "RATE", 4, {}, 4);
  e.f32(120.0f);
  e.u8(0);
  param_head(1, "LABELS", -1, {4, 2}, 8);
  for (char c : std::string("A   B   ")) e.u8(c);
  e.u8(0);
  param_head(1, "UNITS", -1, {2}, 2);
  e.u8('m');
  e.u8('m');
  e.u8(0);
  e.u8(0);  // end of parameters
  e.u8(0);
  e.pad();
  while (e.out.size() < 3 * 512) e.u8(0);
  // Data.
  for (int t = 0; t < frames; ++t) {
    const double a[3] = {0.5 * t, 1.0 * t, -1.5 * t};
    const bool b_ok = t % 2 == 0;
    const double b[3] = {10.0, 20.0 + t, 30.0};
    auto point = [&](const double* p, bool ok, int residual) {
      const int word = ok ? residual : -1;
      if (floats) {
        for (int k = 0; k < 3; ++k) e.f32(static_cast<float>(p[k]));
        e.f32(static_cast<float>(word));
      } else {
        for (int k = 0; k < 3; ++k) e.u16(static_cast<int>(std::lround(p[k] / 0.5)));
        e.u16(word);
      }
    };
    point(a, true, 3);
    point(b, b_ok, 0);
    for (int k = 0; k < analog; ++k) {
      if (floats) {
        e.f32(1.0f);
      } else {
        e.u16(1);
      }
    }
  }
  return e.out;
}

std::uint64_t error_offset(const std::vector<std::uint8_t>& bytes) {
  try {
    parse_c3d(bytes, "bad.c3d");
  } catch (const ParseError& e) {
    EXPECT_TRUE(e.byte_offset().has_value()) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.c3d"), std::string::npos);
    return e.byte_offset().value_or(~0ull);
  }
  ADD_FAILURE() << "no ParseError";
  return ~0ull;
}

}  // namespace

TEST(C3dReader, AllProcessorsAndStoragesDecodeTheSame) {
  for (auto proc : {C3dProcessor::kIntel, C3dProcessor::kDec, C3dProcessor::kMips}) {
    for (bool floats : {false, true}) {
      SCOPED_TRACE(std::string(to_string(proc)) + (floats ? " float" : " int"));
      const auto bytes = make_c3d(proc, floats, 5, -1, 3);
      const C3dFile c = parse_c3d(bytes, "synthetic.c3d");
      EXPECT_EQ(c.processor, proc);
      EXPECT_EQ(c.float_storage, floats);
      ASSERT_EQ(c.frame_count(), 5);
      ASSERT_EQ(c.labels, (std::vector<std::string>{"A", "B"}));
      EXPECT_EQ(c.units, "mm");
      EXPECT_DOUBLE_EQ(c.rate, 120.0);  // POINT:RATE wins over the header
      EXPECT_EQ(c.analog_per_frame, 3);
      for (int t = 0; t < 5; ++t) {
        EXPECT_NEAR(c.point(t, 0).x(), 0.5 * t, 1e-6);
        EXPECT_NEAR(c.point(t, 0).y(), 1.0 * t, 1e-6);
        EXPECT_NEAR(c.point(t, 0).z(), -1.5 * t, 1e-6);
        EXPECT_EQ(c.valid(t, 0), 1);
        EXPECT_NEAR(c.residuals(t, 0), 1.5, 1e-6);  // word 3 × |scale|
        EXPECT_EQ(c.valid(t, 1), t % 2 == 0 ? 1 : 0);
        if (t % 2 == 0) {
          EXPECT_NEAR(c.point(t, 1).y(), 20.0 + t, 1e-6);
        }
      }
    }
  }
}

TEST(C3dReader, DecFloatIsConvertedNotByteSwapped) {
  // 1.0 in VAX F-float is the word pair 0x4080 0x0000, stored little-endian: 80 40 00 00.
  auto bytes = make_c3d(C3dProcessor::kDec, true, 1);
  const std::size_t first = 3 * 512;
  bytes[first + 0] = 0x80;
  bytes[first + 1] = 0x40;
  bytes[first + 2] = 0x00;
  bytes[first + 3] = 0x00;
  // -2.5: IEEE 0xC0200000 ×4 → 0xC1200000; VAX words 0xC120 0x0000 → bytes 20 C1 00 00.
  bytes[first + 4] = 0x20;
  bytes[first + 5] = 0xC1;
  bytes[first + 6] = 0x00;
  bytes[first + 7] = 0x00;
  const C3dFile c = parse_c3d(bytes, "dec.c3d");
  EXPECT_EQ(c.point(0, 0).x(), 1.0);
  EXPECT_EQ(c.point(0, 0).y(), -2.5);
}

TEST(C3dReader, ShortDataSectionIsReadToItsEndWithAWarning) {
  auto bytes = make_c3d(C3dProcessor::kIntel, true, 10, 20);
  bytes.resize(bytes.size() - 7);  // and a torn last frame
  const C3dFile c = parse_c3d(bytes, "short.c3d");
  EXPECT_EQ(c.frame_count(), 9);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("promises 20"), std::string::npos);
}

TEST(C3dReader, MalformedInputNamesTheByteOffset) {
  const auto good = make_c3d(C3dProcessor::kIntel, false, 3);
  EXPECT_EQ(error_offset({good.begin(), good.begin() + 100}), 0u);  // truncated header
  auto bad_key = good;
  bad_key[1] = 0x51;
  EXPECT_EQ(error_offset(bad_key), 1u);
  auto bad_proc = good;
  bad_proc[512 + 3] = 99;
  EXPECT_EQ(error_offset(bad_proc), 515u);
  auto bad_block = good;
  bad_block[0] = 200;  // parameter section far past the end
  EXPECT_EQ(error_offset(bad_block), 199u * 512u);
  // A parameter that declares 255×255 floats: checked against the file size, not allocated.
  auto huge = good;
  // POINT group entry: 4+(2+5+2+1)=14 bytes in; USED entry header then type at +2+4+2.
  const std::size_t used_type = 512 + 4 + 1 + 1 + 5 + 2 + 1 + 1 + 1 + 4 + 2;
  ASSERT_EQ(huge[used_type], 2);
  huge[used_type] = 4;
  huge[used_type + 1] = 2;  // two dimensions...
  huge[used_type + 2] = 255;
  huge[used_type + 3] = 255;
  auto truncated = huge;
  truncated.resize(1100);
  EXPECT_EQ(error_offset(truncated), used_type + 3);  // the dimension that makes it too big
  // Eight dimensions of 255 would overflow a 64-bit element count; rejected just the same.
  auto overflow = good;
  overflow[used_type] = 4;
  overflow[used_type + 1] = 8;
  for (std::size_t d = 0; d < 8; ++d) overflow[used_type + 2 + d] = 255;
  EXPECT_EQ(error_offset(overflow), used_type + 3);
  auto bad_type = good;
  bad_type[used_type] = 3;
  EXPECT_EQ(error_offset(bad_type), used_type);
  auto bad_data_start = good;
  bad_data_start[16] = 1;
  bad_data_start[17] = 0;
  EXPECT_EQ(error_offset(bad_data_start), 16u);
}

TEST(C3dWriter, RoundTripsThroughTheReader) {
  test::TempDir dir;
  const auto path = dir.path() / "out.c3d";
  {
    C3dWriter w(path, {"LFHD", "RFHD", "C7"}, 120.0, "m");
    for (int t = 0; t < 30; ++t) {
      const double xyz[9] = {0.1 * t, 1, 2, 3, 4, 5, -1, -2, -3.25};
      const std::uint8_t valid[3] = {1, static_cast<std::uint8_t>(t % 3 != 0), 1};
      const float res[3] = {0.0f, 2.0f, 7.0f};
      w.append(xyz, valid, res);
    }
    EXPECT_EQ(w.frames_written(), 30);
  }
  const C3dFile c = read_c3d(path);
  EXPECT_EQ(c.labels, (std::vector<std::string>{"LFHD", "RFHD", "C7"}));
  EXPECT_EQ(c.units, "m");
  EXPECT_DOUBLE_EQ(c.rate, 120.0);
  ASSERT_EQ(c.frame_count(), 30);
  EXPECT_TRUE(c.warnings.empty());
  EXPECT_NEAR(c.point(29, 0).x(), 2.9, 1e-6);
  EXPECT_EQ(c.point(5, 2).z(), -3.25);
  EXPECT_EQ(c.valid(3, 1), 0);
  EXPECT_EQ(c.valid(4, 1), 1);
  EXPECT_EQ(c.residuals(4, 2), 7.0f);
  EXPECT_EQ(c.parameter("POINT", "FRAMES")->numbers.at(0), 30.0);
}

TEST(C3dWriter, MoreThan65535Frames) {
  test::TempDir dir;
  const auto path = dir.path() / "long.c3d";
  {
    C3dWriter w(path, {"M"}, 1000.0);
    for (int t = 0; t < 70000; ++t) {
      const double xyz[3] = {static_cast<double>(t % 1000), 0, 0};
      w.append(xyz);
    }
  }
  const C3dFile c = read_c3d(path);
  ASSERT_EQ(c.frame_count(), 70000);
  EXPECT_EQ(c.point(69999, 0).x(), 999.0);
  EXPECT_TRUE(c.warnings.empty());
}

TEST(C3dWriter, UnfinishedRecordingStillReads) {
  test::TempDir dir;
  const auto path = dir.path() / "cut.c3d";
  C3dWriter w(path, {"M"}, 100.0);
  const double xyz[3] = {1, 2, 3};
  for (int i = 0; i < 4; ++i) w.append(xyz);
  w.flush();
  // Not finished: the header still says 0 frames, the data section holds 4.
  EXPECT_EQ(read_c3d(path).frame_count(), 0);
  C3dReadOptions o;
  o.trust_data_size = true;
  const C3dFile cut = read_c3d(path, o);
  EXPECT_EQ(cut.frame_count(), 4);
  EXPECT_EQ(cut.warnings.size(), 1u);
  w.finish();
  EXPECT_EQ(read_c3d(path).frame_count(), 4);
  EXPECT_THROW(w.append(xyz), Error);
}

// ---------------------------------------------------------------------------------------------
// Files from other writers, built byte by byte (any byte order): a header, a parameter section
// of the entries a test adds, and whatever data the test writes after it.

namespace {

class C3dBuilder {
 public:
  explicit C3dBuilder(C3dProcessor proc) : e_{proc, {}} {}
  Encoder& enc() { return e_; }
  std::vector<std::uint8_t>& bytes() { return e_.out; }

  // The 512-byte header; the parameter section starts in block 2.
  void header(int points, int analog, int first, int last, float scale, int data_block,
              float rate) {
    e_.u8(2);
    e_.u8(0x50);
    e_.u16(points);
    e_.u16(analog);
    e_.u16(first);
    e_.u16(last);
    e_.u16(0);
    e_.f32(scale);
    e_.u16(data_block);
    e_.u16(0);
    e_.f32(rate);
    e_.pad();
    e_.u8(1);
    e_.u8(0x50);
    e_.u8(0);  // block count: set by end_parameters()
    e_.u8(static_cast<int>(e_.proc));
  }
  // Each returns the file offset of the entry's "next" word.
  std::size_t group(int id, const std::string& n) {
    e_.u8(static_cast<int>(n.size()));
    e_.u8(-id);
    for (char c : n) e_.u8(c);
    const std::size_t at = e_.out.size();
    e_.u16(3);
    e_.u8(0);
    return at;
  }
  std::size_t head(int id, const std::string& n, int type, const std::vector<int>& dims,
                   int data_bytes) {
    e_.u8(static_cast<int>(n.size()));
    e_.u8(id);
    for (char c : n) e_.u8(c);
    const std::size_t at = e_.out.size();
    e_.u16(static_cast<int>(2 + 2 + dims.size() + static_cast<std::size_t>(data_bytes) + 1));
    e_.u8(type);
    e_.u8(static_cast<int>(dims.size()));
    for (int d : dims) e_.u8(d);
    return at;
  }
  std::size_t i16(int id, const std::string& n, int v) {
    const auto at = head(id, n, 2, {}, 2);
    e_.u16(v);
    e_.u8(0);
    return at;
  }
  std::size_t f32(int id, const std::string& n, float v) {
    const auto at = head(id, n, 4, {}, 4);
    e_.f32(v);
    e_.u8(0);
    return at;
  }
  std::size_t strings(int id, const std::string& n, const std::vector<std::string>& v) {
    std::size_t len = 1;
    for (const auto& s : v) len = std::max(len, s.size());
    const auto at = head(id, n, -1, {static_cast<int>(len), static_cast<int>(v.size())},
                         static_cast<int>(len * v.size()));
    for (auto s : v) {
      s.resize(len, ' ');
      for (char c : s) e_.u8(c);
    }
    e_.u8(0);
    return at;
  }
  // Overwrites the "next" word at `at` (in the file's byte order).
  void set_next(std::size_t at, int v) {
    Encoder w{e_.proc, {}};
    w.u16(v);
    e_.out[at] = w.out[0];
    e_.out[at + 1] = w.out[1];
  }
  // A terminating entry, then zeros up to the start of `data_block` (and the block count).
  void end_parameters(int data_block, bool terminate = true) {
    if (terminate) {
      e_.u8(0);
      e_.u8(0);
    }
    const std::size_t data_start = static_cast<std::size_t>(data_block - 1) * 512;
    EXPECT_LE(e_.out.size(), data_start);
    while (e_.out.size() < data_start) e_.u8(0);
    e_.out[512 + 2] = static_cast<std::uint8_t>(data_block - 2);
  }
  void pad_to_block(int block) {
    while (e_.out.size() < static_cast<std::size_t>(block - 1) * 512) e_.u8(0);
  }

 private:
  Encoder e_;
};

// One marker "M" at (t, 2t, 3t) for `frames` frames (float storage), POINT:* and a rate of 100 Hz.
// Returns the offset of POINT:LABELS's "next" word (the last entry before the terminator).
std::size_t point_parameters(C3dBuilder& b, int frames) {
  b.group(1, "POINT");
  b.i16(1, "USED", 1);
  b.f32(1, "SCALE", -1.0f);
  b.f32(1, "RATE", 100.0f);
  b.i16(1, "FRAMES", frames);
  return b.strings(1, "LABELS", {"M"});
}

void point_frames(C3dBuilder& b, int frames) {
  for (int t = 0; t < frames; ++t) {
    b.enc().f32(static_cast<float>(t));
    b.enc().f32(static_cast<float>(2 * t));
    b.enc().f32(static_cast<float>(3 * t));
    b.enc().f32(0.0f);
  }
}

std::string error_text(const std::vector<std::uint8_t>& bytes) {
  try {
    parse_c3d(bytes, "bad.c3d");
  } catch (const ParseError& e) {
    return e.what();
  }
  return "(no ParseError)";
}

const C3dProcessor kByteOrders[] = {C3dProcessor::kIntel, C3dProcessor::kMips};

}  // namespace

TEST(C3dParameterWalk, StopsAtTheEndOfTheParameterSection) {
  // SGI writers leave the last parameter's "next" pointing past the section: the walk must end
  // there, not read the data section as parameters ("unknown data type" deep in the file).
  for (auto proc : kByteOrders) {
    SCOPED_TRACE(to_string(proc));
    C3dBuilder b(proc);
    b.header(1, 0, 1, 3, -1.0f, 4, 100.0f);
    const std::size_t last = point_parameters(b, 3);
    b.end_parameters(4, /*terminate=*/false);
    const std::size_t data = 3 * 512;
    b.set_next(last, static_cast<int>(data - last));  // lands on the first frame
    // The first frame's bytes read as an entry "X" of group 1 with data type 7.
    b.enc().u8(1);
    b.enc().u8(1);
    b.enc().u8('X');
    b.enc().u16(5);
    b.enc().u8(7);
    b.enc().u8(0);
    b.enc().u8(0);
    for (int k = 0; k < 8; ++k) b.enc().u8(0);
    point_frames(b, 2);
    const C3dFile c = parse_c3d(b.bytes(), "sgi.c3d");
    EXPECT_EQ(c.labels, std::vector<std::string>{"M"});
    ASSERT_EQ(c.frame_count(), 3);
    EXPECT_EQ(c.point(2, 0), Eigen::Vector3d(1, 2, 3));
    EXPECT_EQ(c.parameters.size(), 5u);  // POINT's five, nothing from the data section
    EXPECT_EQ(c.parameter("POINT", "X"), nullptr);
    EXPECT_TRUE(c.warnings.empty());
  }
}

TEST(C3dParameterWalk, NextOffsetInsideTheEntryIsAnErrorAtItsOffset) {
  for (auto proc : kByteOrders) {
    SCOPED_TRACE(to_string(proc));
    // A group whose "next" (1) points into its own "next" word.
    {
      C3dBuilder b(proc);
      b.header(1, 0, 1, 1, -1.0f, 4, 100.0f);
      const std::size_t g = b.group(1, "POINT");
      b.i16(1, "USED", 1);
      b.end_parameters(4);
      point_frames(b, 1);
      b.set_next(g, 1);
      EXPECT_EQ(error_offset(b.bytes()), g);
      EXPECT_NE(error_text(b.bytes()).find("inside"), std::string::npos) << error_text(b.bytes());
    }
    // A string parameter whose "next" points into its own data, where the characters spell
    // another valid entry: read as it is, the walk would pick up a parameter that is not there.
    {
      C3dBuilder b(proc);
      b.header(1, 0, 1, 1, -1.0f, 4, 100.0f);
      point_parameters(b, 1);
      const std::size_t at = b.head(1, "NOTE", -1, {12}, 12);
      const std::size_t data = b.bytes().size();
      Encoder inner{proc, {}};
      inner.u8(1);
      inner.u8(1);
      inner.u8('Y');
      inner.u16(0);  // last entry
      inner.u8(2);
      inner.u8(0);
      inner.u16(7);
      while (inner.out.size() < 12) inner.u8(' ');
      b.bytes().insert(b.bytes().end(), inner.out.begin(), inner.out.end());
      b.enc().u8(0);
      b.set_next(at, static_cast<int>(data - at));
      b.end_parameters(4);
      point_frames(b, 1);
      EXPECT_EQ(error_offset(b.bytes()), at);
    }
    // Going backwards (a negative offset) is an error at the word too.
    {
      C3dBuilder b(proc);
      b.header(1, 0, 1, 1, -1.0f, 4, 100.0f);
      point_parameters(b, 1);
      const std::size_t at = b.i16(1, "LAST", 0);
      b.end_parameters(4);
      point_frames(b, 1);
      b.set_next(at, -20);
      EXPECT_EQ(error_offset(b.bytes()), at);
    }
  }
}

TEST(C3dParameterWalk, OverlappingEntriesAreRefusedBeforeTheyAreAllocated) {
  // Entries whose "next" is the start of their own data, and whose data is the same entry over
  // and over: every 9 bytes an entry declaring 255×255 bytes. A walk that follows them stores
  // 65025 values per 9 bytes of file: from this 70 KB section ~700 entries, 350 MB of doubles;
  // from a 240 KB file, gigabytes. Refused at the first entry's "next" word instead.
  for (auto proc : kByteOrders) {
    SCOPED_TRACE(to_string(proc));
    C3dBuilder b(proc);
    b.header(1, 0, 1, 1, -1.0f, 140, 100.0f);
    point_parameters(b, 1);
    const std::size_t first = b.bytes().size() + 3;  // its "next" word
    Encoder pat{proc, {}};
    pat.u8(1);
    pat.u8(1);
    pat.u8('Z');
    pat.u16(6);  // next = the first byte after the dimensions: the data
    pat.u8(1);   // bytes
    pat.u8(2);
    pat.u8(255);
    pat.u8(255);
    while (b.bytes().size() + pat.out.size() < 139 * 512 - 16) {
      b.bytes().insert(b.bytes().end(), pat.out.begin(), pat.out.end());
    }
    b.end_parameters(140);
    point_frames(b, 1);
    EXPECT_EQ(error_offset(b.bytes()), first);
  }
}

TEST(C3dParameterWalk, ParameterDataMustFitTheSection) {
  // A parameter that claims 255×255 floats: the file holds that many bytes (a long data
  // section), but the parameter section does not. The error names the dimension.
  for (auto proc : kByteOrders) {
    SCOPED_TRACE(to_string(proc));
    C3dBuilder b(proc);
    b.header(1, 0, 1, 20000, -1.0f, 4, 100.0f);
    point_parameters(b, 20000);
    b.head(1, "BIG", 4, {255, 255}, 0);
    const std::size_t second_dim = b.bytes().size() - 1;
    b.end_parameters(4);
    point_frames(b, 20000);
    EXPECT_EQ(error_offset(b.bytes()), second_dim);
  }
}

// ---------------------------------------------------------------------------------------------
// Segment rotations (the ROTATION group as ezc3d writes it).

namespace {

// Element (r, c) of segment s's matrix in rotation frame t: exact in a float.
float rot_value(int t, int s, int r, int c) {
  return static_cast<float>(1000 * t + 100 * s + 10 * r + c);
}

struct RotationFile {
  std::vector<std::uint8_t> bytes;
  std::size_t data_start_entry = 0;  // file offset of ROTATION:DATA_START's entry
};

// `points` markers (0 or 1) for `frames` frames at 100 Hz, and two segments "pelvis" and
// "thigh" at `rot_rate` Hz from block 6 (the points, if any, in block 4). Segment 1 of rotation
// frame 1 has reliability -1 (invalid). `rot_frames` rotation frames are written.
RotationFile make_rotations(C3dProcessor proc, int points, int frames, float rot_rate,
                            int rot_frames, int data_start_block = 6) {
  C3dBuilder b(proc);
  b.header(points, 0, 1, frames, -1.0f, 4, 100.0f);
  b.group(1, "POINT");
  b.i16(1, "USED", points);
  b.f32(1, "SCALE", -1.0f);
  b.f32(1, "RATE", 100.0f);
  b.i16(1, "FRAMES", frames);
  if (points > 0) b.strings(1, "LABELS", {"M"});
  b.group(2, "ROTATION");
  b.i16(2, "USED", 2);
  RotationFile out;
  out.data_start_entry = b.i16(2, "DATA_START", data_start_block) - 2 - 10;
  b.f32(2, "RATE", rot_rate);
  b.strings(2, "LABELS", {"pelvis", "thigh"});
  b.end_parameters(4);
  point_frames(b, points > 0 ? frames : 0);
  b.pad_to_block(6);
  for (int t = 0; t < rot_frames; ++t) {
    for (int s = 0; s < 2; ++s) {
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) b.enc().f32(rot_value(t, s, r, c));
      }
      b.enc().f32(t == 1 && s == 1 ? -1.0f : 0.25f);
    }
  }
  out.bytes = std::move(b.bytes());
  return out;
}

void expect_rotations(const C3dFile& c, int rot_frames) {
  EXPECT_EQ(c.rotation_labels, (std::vector<std::string>{"pelvis", "thigh"}));
  EXPECT_EQ(c.rotation_count(), 2);
  ASSERT_EQ(c.rotation_frame_count(), rot_frames);
  for (int t = 0; t < rot_frames; ++t) {
    for (int s = 0; s < 2; ++s) {
      const Eigen::Matrix4d m = c.rotation(t, s);
      for (int r = 0; r < 4; ++r) {
        for (int k = 0; k < 4; ++k) EXPECT_EQ(m(r, k), rot_value(t, s, r, k));
      }
      const bool ok = !(t == 1 && s == 1);
      EXPECT_EQ(c.rotation_valid(t, s), ok ? 1 : 0);
      EXPECT_EQ(c.rotation_reliability(t, s), ok ? 0.25f : -1.0f);
    }
  }
}

}  // namespace

TEST(C3dRotations, AfterThePoints) {
  for (auto proc : {C3dProcessor::kIntel, C3dProcessor::kMips, C3dProcessor::kDec}) {
    SCOPED_TRACE(to_string(proc));
    const auto f = make_rotations(proc, 1, 3, 100.0f, 3);
    const C3dFile c = parse_c3d(f.bytes, "rot.c3d");
    EXPECT_TRUE(c.warnings.empty());
    ASSERT_EQ(c.frame_count(), 3);
    EXPECT_EQ(c.point(2, 0), Eigen::Vector3d(2, 4, 6));
    EXPECT_EQ(c.rotation_ratio, 1);
    EXPECT_DOUBLE_EQ(c.rotation_rate, 100.0);
    expect_rotations(c, 3);
    C3dReadOptions head;
    head.read_points = false;
    const C3dFile h = parse_c3d(f.bytes, "rot.c3d", head);
    EXPECT_EQ(h.frame_count(), 3);
    EXPECT_EQ(h.rotation_frame_count(), 3);
    EXPECT_EQ(h.rotation_labels, c.rotation_labels);
  }
}

TEST(C3dRotations, InsteadOfPointsGiveTheFrames) {
  // No points and no analog channels: the frames are the rotations' (two per point frame).
  for (auto proc : kByteOrders) {
    SCOPED_TRACE(to_string(proc));
    const auto f = make_rotations(proc, 0, 4, 200.0f, 8);
    const C3dFile c = parse_c3d(f.bytes, "rot-only.c3d");
    EXPECT_TRUE(c.warnings.empty()) << c.warnings.front();
    EXPECT_EQ(c.point_count(), 0);
    EXPECT_EQ(c.frame_count(), 4);
    EXPECT_EQ(c.rotation_ratio, 2);
    EXPECT_DOUBLE_EQ(c.rotation_rate, 200.0);
    expect_rotations(c, 8);
  }
}

TEST(C3dRotations, ShortOrMisplacedRotationData) {
  for (auto proc : kByteOrders) {
    SCOPED_TRACE(to_string(proc));
    // Five of eight rotation frames and a torn sixth: read to the last whole one, with a warning.
    auto f = make_rotations(proc, 0, 4, 200.0f, 6);
    f.bytes.resize(f.bytes.size() - 10);
    const C3dFile c = parse_c3d(f.bytes, "cut.c3d");
    ASSERT_EQ(c.warnings.size(), 1u);
    EXPECT_NE(c.warnings[0].find("promises 8 rotation frames"), std::string::npos);
    EXPECT_EQ(c.rotation_frame_count(), 5);
    EXPECT_EQ(c.frame_count(), 2);
    // Rotation data "inside" the parameter section: an error at ROTATION:DATA_START.
    const auto bad = make_rotations(proc, 1, 3, 100.0f, 3, 3);
    EXPECT_EQ(error_offset(bad.bytes), bad.data_start_entry);
  }
}
