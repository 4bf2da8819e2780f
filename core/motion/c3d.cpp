#include "core/motion/c3d.hpp"

#include "core/common/error.hpp"
#include "core/common/log.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>

namespace toonstage::motion {

const char* to_string(C3dProcessor p) {
  switch (p) {
    case C3dProcessor::kIntel: return "intel";
    case C3dProcessor::kDec: return "dec";
    case C3dProcessor::kMips: return "mips";
  }
  return "?";
}

namespace {

constexpr std::size_t kBlock = 512;

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(std::string s) {
  while (!s.empty() && (std::isspace(static_cast<unsigned char>(s.back())) || s.back() == '\0')) {
    s.pop_back();
  }
  std::size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

// Byte access with the processor's number formats and bounds checks that name the offset.
class Bytes {
 public:
  Bytes(std::span<const std::uint8_t> b, const std::string& name) : b_(b), name_(name) {}

  [[noreturn]] void fail(std::uint64_t at, const std::string& msg) const {
    throw ParseError(name_, ParseError::AtByte{at}, msg);
  }
  void need(std::uint64_t at, std::uint64_t n, const char* what) const {
    if (at > b_.size() || n > b_.size() - at) {
      fail(at, std::string(what) + " runs past the end of the file (" + std::to_string(b_.size()) +
                   " bytes)");
    }
  }
  std::size_t size() const { return b_.size(); }
  std::uint8_t u8(std::uint64_t at) const {
    need(at, 1, "a byte");
    return b_[at];
  }
  std::int8_t i8(std::uint64_t at) const { return static_cast<std::int8_t>(u8(at)); }
  std::uint16_t u16(std::uint64_t at) const {
    need(at, 2, "a 16-bit word");
    return decode_u16(b_.data() + at);
  }
  std::int16_t i16(std::uint64_t at) const { return static_cast<std::int16_t>(u16(at)); }
  float f32(std::uint64_t at) const {
    need(at, 4, "a float");
    return decode_f32(b_.data() + at);
  }
  std::uint16_t decode_u16(const std::uint8_t* p) const {
    return big_ ? static_cast<std::uint16_t>(p[0] << 8 | p[1])
                : static_cast<std::uint16_t>(p[1] << 8 | p[0]);
  }
  float decode_f32(const std::uint8_t* p) const {
    std::uint32_t u = 0;
    if (proc_ == C3dProcessor::kMips) {
      u = std::uint32_t{p[0]} << 24 | std::uint32_t{p[1]} << 16 | std::uint32_t{p[2]} << 8 | p[3];
    } else if (proc_ == C3dProcessor::kIntel) {
      u = std::uint32_t{p[3]} << 24 | std::uint32_t{p[2]} << 16 | std::uint32_t{p[1]} << 8 | p[0];
    } else {
      // VAX F-float: two little-endian 16-bit words, high word first. Same field layout as IEEE
      // single (sign, 8-bit exponent, 23-bit fraction) but bias 128 and a 0.1f mantissa, so the
      // value is the IEEE reading divided by 4; exponent 0 is zero (or a reserved operand).
      u = std::uint32_t{p[1]} << 24 | std::uint32_t{p[0]} << 16 | std::uint32_t{p[3]} << 8 | p[2];
      if ((u & 0x7f800000u) == 0) return 0.0f;
      return std::bit_cast<float>(u) / 4.0f;
    }
    return std::bit_cast<float>(u);
  }
  void set_processor(C3dProcessor p) {
    proc_ = p;
    big_ = p == C3dProcessor::kMips;
  }
  const std::uint8_t* data() const { return b_.data(); }

 private:
  std::span<const std::uint8_t> b_;
  const std::string& name_;
  C3dProcessor proc_ = C3dProcessor::kIntel;
  bool big_ = false;
};

const C3dParameter* find_param(const std::vector<C3dParameter>& ps, const std::string& group,
                               const std::string& name) {
  const std::string g = upper(group);
  const std::string n = upper(name);
  for (const auto& p : ps) {
    if (upper(p.group) == g && upper(p.name) == n) return &p;
  }
  return nullptr;
}

std::optional<double> first_number(const C3dParameter* p) {
  if (!p || p->numbers.empty()) return std::nullopt;
  return p->numbers.front();
}

// Walks the entries from `start` + 4 to `end`, the end of the parameter section (parse_c3d
// works it out). Every entry is checked against the section, not the file: a count a
// dimension declares, the data, the name. The walk only moves forward, past each entry's data,
// so what it stores is bounded by the section's size.
void parse_parameters(const Bytes& b, std::uint64_t start, std::uint64_t end, C3dFile& out) {
  std::map<int, std::string> groups;
  struct Pending {
    int group_id;
    C3dParameter p;
  };
  std::vector<Pending> params;
  auto need = [&](std::uint64_t at, std::uint64_t n, const std::string& what) {
    if (at > end || n > end - at) {
      b.fail(at, what + " runs past the end of the parameter section (byte " + std::to_string(end) +
                     ")");
    }
  };
  std::uint64_t at = start + 4;
  for (int guard = 0; guard < 1000000; ++guard) {
    if (at + 2 > end) {
      out.warnings.push_back("parameter section ends without a terminating entry");
      break;
    }
    const int nchars = std::abs(static_cast<int>(b.i8(at)));
    const int id = b.i8(at + 1);
    if (nchars == 0) break;
    const std::uint64_t entry = at;
    need(at + 2, static_cast<std::uint64_t>(nchars) + 2, "a parameter name");
    std::string name(reinterpret_cast<const char*>(b.data() + at + 2),
                     static_cast<std::size_t>(nchars));
    const std::uint64_t next_at = at + 2 + static_cast<std::uint64_t>(nchars);
    const int next = b.i16(next_at);
    std::uint64_t p = next_at + 2;  // past the entry's fixed part and data, once read
    std::string* description = nullptr;
    if (id < 0) {
      groups[-id] = trim(name);
    } else if (id > 0) {
      Pending pend;
      pend.group_id = id;
      C3dParameter& par = pend.p;
      par.name = trim(name);
      par.offset = entry;
      need(p, 2, "parameter '" + par.name + "'");
      par.type = b.i8(p);
      if (par.type != -1 && par.type != 1 && par.type != 2 && par.type != 4) {
        b.fail(p, "parameter '" + par.name + "' has unknown data type " + std::to_string(par.type));
      }
      const int ndims = b.u8(p + 1);
      p += 2;
      need(p, static_cast<std::uint64_t>(ndims), "the dimensions of parameter '" + par.name + "'");
      const std::uint64_t room = end - (p + static_cast<std::uint64_t>(ndims));
      for (int d = 0; d < ndims; ++d)
        par.dimensions.push_back(b.u8(p + static_cast<std::uint64_t>(d)));
      // A zero dimension makes an empty parameter (Vicon writes 80×0 string arrays), however
      // large the others are.
      const bool empty =
          std::find(par.dimensions.begin(), par.dimensions.end(), 0) != par.dimensions.end();
      std::uint64_t count = empty ? 0 : 1;
      for (int d = 0; d < ndims && !empty; ++d) {
        count *= static_cast<std::uint64_t>(par.dimensions[static_cast<std::size_t>(d)]);
        // Every element takes at least a byte of the section: checked at each dimension, so the
        // product can neither overflow nor size an allocation past what the section holds.
        if (count > room) {
          b.fail(
              p + static_cast<std::uint64_t>(d),
              "parameter '" + par.name + "' declares more data than the parameter section holds");
        }
      }
      p += static_cast<std::uint64_t>(ndims);
      const std::uint64_t elem = static_cast<std::uint64_t>(std::abs(par.type));
      need(p, count * elem, "data of parameter '" + par.name + "'");
      if (par.type == -1) {
        // Strings: the first dimension is the length, the rest count the strings.
        const std::size_t len =
            par.dimensions.empty() ? 1 : static_cast<std::size_t>(par.dimensions[0]);
        const std::size_t n = len == 0 ? 0 : count / len;
        for (std::size_t s = 0; s < n; ++s) {
          par.strings.push_back(
              trim(std::string(reinterpret_cast<const char*>(b.data() + p + s * len), len)));
        }
      } else {
        par.numbers.reserve(count);
        for (std::uint64_t i = 0; i < count; ++i) {
          const std::uint64_t q = p + i * elem;
          if (par.type == 1) {
            par.numbers.push_back(static_cast<double>(b.u8(q)));
          } else if (par.type == 2) {
            par.numbers.push_back(static_cast<double>(b.i16(q)));
          } else {
            par.numbers.push_back(static_cast<double>(b.f32(q)));
          }
        }
      }
      p += count * elem;
      params.push_back(std::move(pend));
      description = &params.back().p.description;
    }
    // `p` is the end of what the entry must hold; "next" has to point at or past it.
    if (next < 0) {
      b.fail(next_at, "negative offset to the next parameter (" + std::to_string(next) +
                          ": the walk would go backwards)");
    }
    const std::uint64_t target = next_at + static_cast<std::uint64_t>(next);
    if (next != 0 && target < p) {
      b.fail(next_at, "offset to the next parameter (" + std::to_string(next) +
                          ") points inside this entry, which runs to byte " + std::to_string(p));
    }
    // The description (a length byte and text), when it lies before the next entry and inside
    // the section.
    const std::uint64_t limit = next == 0 ? end : std::min(target, end);
    if (description && p < limit) {
      const auto dlen = static_cast<std::uint64_t>(b.u8(p));
      if (p + 1 + dlen <= limit) {
        *description = trim(std::string(reinterpret_cast<const char*>(b.data() + p + 1),
                                        static_cast<std::size_t>(dlen)));
      }
    }
    if (next == 0) break;
    // A last entry whose "next" points past the section (common in files from SGI writers):
    // the section ends there, whatever the bytes beyond it look like.
    if (target >= end) break;
    at = target;
  }
  for (auto& pend : params) {
    auto it = groups.find(pend.group_id);
    pend.p.group = it == groups.end() ? "GROUP" + std::to_string(pend.group_id) : it->second;
    out.parameters.push_back(std::move(pend.p));
  }
}

// A parameter value used as a count or a 16-bit word. A corrupt file (or a float parameter where
// an integer was expected) can hold anything: non-finite or absurd values become 0 instead of an
// undefined float-to-integer conversion.
std::int64_t to_integer(double v) {
  if (!std::isfinite(v) || std::fabs(v) > 1e15) return 0;
  return static_cast<std::int64_t>(v);
}
std::uint16_t to_word(double v) {
  return static_cast<std::uint16_t>(to_integer(v) & 0xFFFF);
}

// An unsigned 16-bit count that a writer stored in a signed parameter.
std::optional<std::int64_t> unsigned_count(const C3dParameter* p) {
  auto v = first_number(p);
  if (!v) return std::nullopt;
  if (p->type == 2 && *v < 0) return to_integer(*v) + 65536;
  return to_integer(*v);
}

// GROUP:LABELS, LABELS2, ... in order, `count` of them; names GROUP<n> where they run out.
std::vector<std::string> labels_of(const C3dFile& f, const std::string& group, int count) {
  std::vector<std::string> labels;
  for (int k = 1; k < 1000 && static_cast<int>(labels.size()) < count; ++k) {
    const auto* p = f.parameter(group, k == 1 ? "LABELS" : "LABELS" + std::to_string(k));
    if (!p) break;
    for (const auto& s : p->strings) {
      if (static_cast<int>(labels.size()) < count) labels.push_back(s);
    }
  }
  while (static_cast<int>(labels.size()) < count) {
    labels.push_back(group + std::to_string(labels.size() + 1));
  }
  return labels;
}

// Where the ROTATION group's data is and how it is laid out (see c3d.hpp).
struct RotationLayout {
  int segments = 0;
  std::uint64_t start = 0;  // byte offset of the first rotation frame
  int ratio = 1;            // rotation frames per point frame
  std::uint64_t frame_bytes() const { return static_cast<std::uint64_t>(segments) * 17 * 4; }
};

RotationLayout rotation_layout(const Bytes& b, std::uint64_t params_end, C3dFile& out) {
  RotationLayout r;
  const C3dParameter* used = out.parameter("ROTATION", "USED");
  if (!used) return r;
  const std::int64_t n = unsigned_count(used).value_or(0);
  if (n <= 0) return r;
  if (n > 65535) b.fail(used->offset, "ROTATION:USED is out of range");
  const C3dParameter* ds = out.parameter("ROTATION", "DATA_START");
  const std::int64_t block = unsigned_count(ds).value_or(0);
  if (block <= 0) {
    b.fail(ds ? ds->offset : used->offset,
           "ROTATION:USED is " + std::to_string(n) + " but ROTATION:DATA_START is missing or 0");
  }
  r.start = static_cast<std::uint64_t>(block - 1) * kBlock;
  if (r.start < params_end) {
    b.fail(ds->offset, "ROTATION:DATA_START (block " + std::to_string(block) +
                           ") lies inside the header or the parameter section");
  }
  r.segments = static_cast<int>(n);
  // ROTATION:RATIO, else ROTATION:RATE / POINT:RATE (as ezc3d): whole rotation frames per
  // point frame.
  const auto ratio = first_number(out.parameter("ROTATION", "RATIO"));
  const auto rate = first_number(out.parameter("ROTATION", "RATE"));
  if (ratio && std::isfinite(*ratio) && *ratio >= 1.0) {
    r.ratio = static_cast<int>(std::min(to_integer(*ratio), std::int64_t{65535}));
  } else if (rate && std::isfinite(*rate) && *rate > 0.0 && out.rate > 0.0) {
    r.ratio = static_cast<int>(std::clamp(std::round(*rate / out.rate), 1.0, 65535.0));
  }
  out.rotation_ratio = r.ratio;
  out.rotation_rate =
      rate && std::isfinite(*rate) && *rate > 0.0 ? *rate : out.rate * static_cast<double>(r.ratio);
  out.rotation_labels = labels_of(out, "ROTATION", r.segments);
  return r;
}

}  // namespace

const C3dParameter* C3dFile::parameter(const std::string& group, const std::string& name) const {
  return find_param(parameters, group, name);
}

int C3dFile::label_index(const std::string& label) const {
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] == label) return static_cast<int>(i);
  }
  return -1;
}

C3dFile parse_c3d(std::span<const std::uint8_t> bytes, const std::string& name,
                  const C3dReadOptions& options) {
  Bytes b(bytes, name);
  C3dFile out;
  b.need(0, kBlock, "the 512-byte header");
  const int param_block = b.u8(0);
  if (b.u8(1) != 0x50) b.fail(1, "not a C3D file (byte 2 is not 0x50)");
  if (param_block < 1) b.fail(0, "parameter section block number is 0");
  const std::uint64_t pstart = static_cast<std::uint64_t>(param_block - 1) * kBlock;
  b.need(pstart, 4, "the parameter section header");
  const int proc = b.u8(pstart + 3);
  if (proc < 84 || proc > 86) {
    b.fail(pstart + 3, "unknown processor type " + std::to_string(proc) + " (84-86 expected)");
  }
  out.processor = static_cast<C3dProcessor>(proc);
  b.set_processor(out.processor);

  const int header_points = b.u16(2);
  const int header_analog = b.u16(4);
  const int first = b.u16(6);
  const int last = b.u16(8);
  const float header_scale = b.f32(12);
  const int data_block = b.u16(16);
  const int analog_per_channel = b.u16(18);
  const float header_rate = b.f32(20);

  // The parameter section ends where the header says the data starts. Its own block count (the
  // third byte of the section) is used only when the header has no data block: writers get it
  // wrong (c3d.org's Dance.c3d says 3 blocks and fills 6). Never past the file.
  std::uint64_t pend = b.size();
  if (const std::uint64_t d =
          data_block > 0 ? static_cast<std::uint64_t>(data_block - 1) * kBlock : 0;
      d > pstart) {
    pend = d;
  } else if (const int blocks = b.u8(pstart + 2); blocks > 0) {
    pend = pstart + static_cast<std::uint64_t>(blocks) * kBlock;
  }
  pend = std::min<std::uint64_t>(pend, b.size());
  parse_parameters(b, pstart, pend, out);

  out.point_scale = first_number(out.parameter("POINT", "SCALE")).value_or(header_scale);
  if (!std::isfinite(out.point_scale)) b.fail(12, "POINT:SCALE is not finite");
  out.float_storage = out.point_scale < 0.0;
  out.rate = first_number(out.parameter("POINT", "RATE")).value_or(header_rate);
  if (!std::isfinite(out.rate) || out.rate < 0.0) b.fail(20, "bad frame rate");
  if (const auto* u = out.parameter("POINT", "UNITS"); u && !u->strings.empty()) {
    out.units = u->strings.front();
  }
  out.first_frame = first;
  out.analog_per_frame = header_analog;
  if (auto r = first_number(out.parameter("ANALOG", "RATE"))) {
    out.analog_rate = *r;
  } else {
    out.analog_rate = out.rate * analog_per_channel;
  }

  // Points: the header's count lays out the data; POINT:USED should agree.
  const int points = header_points;
  if (auto used = unsigned_count(out.parameter("POINT", "USED")); used && *used != points) {
    out.warnings.push_back("POINT:USED = " + std::to_string(*used) + " but the header says " +
                           std::to_string(points) + "; using the header");
  }
  out.labels = labels_of(out, "POINT", points);

  // Frame count, including the ways writers record more than 65535 frames.
  std::int64_t declared = last >= first ? last - first + 1 : 0;
  {
    std::int64_t extended = 0;
    const auto* s = out.parameter("TRIAL", "ACTUAL_START_FIELD");
    const auto* e = out.parameter("TRIAL", "ACTUAL_END_FIELD");
    if (s && e && s->numbers.size() >= 2 && e->numbers.size() >= 2) {
      auto u32 = [](const C3dParameter* p) {
        return static_cast<std::int64_t>(to_word(p->numbers[0])) +
               65536 * static_cast<std::int64_t>(to_word(p->numbers[1]));
      };
      extended = std::max(extended, u32(e) - u32(s) + 1);
    }
    if (auto lf = first_number(out.parameter("POINT", "LONG_FRAMES"))) {
      extended = std::max(extended, to_integer(*lf));
    }
    if (auto pf = unsigned_count(out.parameter("POINT", "FRAMES"))) {
      extended = std::max(extended, *pf);
    }
    if (declared == 0 || declared >= 65535 || last < first) declared = std::max(declared, extended);
  }

  const std::uint64_t elem = out.float_storage ? 4 : 2;
  const std::uint64_t frame_bytes =
      (4 * static_cast<std::uint64_t>(points) + static_cast<std::uint64_t>(header_analog)) * elem;
  std::uint64_t dstart = data_block > 0 ? static_cast<std::uint64_t>(data_block - 1) * kBlock : 0;
  if (data_block == 0) {
    if (auto ds = unsigned_count(out.parameter("POINT", "DATA_START")); ds && *ds > 0) {
      dstart = static_cast<std::uint64_t>(*ds - 1) * kBlock;
    } else {
      b.fail(16, "data start block is 0");
    }
  }
  if (dstart <= pstart) b.fail(16, "data section starts inside the parameter section");
  const RotationLayout rot = rotation_layout(b, pend, out);
  std::int64_t frames = declared;
  if (frame_bytes > 0) {
    const std::uint64_t avail = dstart >= b.size() ? 0 : (b.size() - dstart) / frame_bytes;
    if (options.trust_data_size && static_cast<std::uint64_t>(declared) != avail) {
      out.warnings.push_back("header declares " + std::to_string(declared) +
                             " frames; reading the " + std::to_string(avail) + " in the file");
      frames = static_cast<std::int64_t>(avail);
    } else if (static_cast<std::uint64_t>(declared) > avail) {
      out.warnings.push_back("header promises " + std::to_string(declared) +
                             " frames but the data section holds " + std::to_string(avail) +
                             "; reading those");
      frames = static_cast<std::int64_t>(avail);
    }
  } else if (rot.segments == 0) {
    if (declared > 0) out.warnings.push_back("no points and no analog channels: no frame data");
    frames = 0;
  }
  // Rotations: `ratio` per point frame, read to the last whole one the file holds. A file with
  // rotations and no points takes its frame count from them.
  std::int64_t rot_frames = 0;
  if (rot.segments > 0) {
    // Saturating: a declared count can be up to 1e15 (POINT:LONG_FRAMES), the ratio 65535.
    const std::int64_t base = frame_bytes > 0 ? frames : declared;
    rot_frames = base > std::numeric_limits<std::int64_t>::max() / rot.ratio
                     ? std::numeric_limits<std::int64_t>::max()
                     : base * rot.ratio;
    const std::uint64_t avail =
        rot.start >= b.size() ? 0 : (b.size() - rot.start) / rot.frame_bytes();
    if (frame_bytes == 0 && options.trust_data_size &&
        static_cast<std::uint64_t>(rot_frames) != avail) {
      out.warnings.push_back("header declares " + std::to_string(rot_frames) +
                             " rotation frames; reading the " + std::to_string(avail) +
                             " in the file");
      rot_frames = static_cast<std::int64_t>(avail);
    } else if (static_cast<std::uint64_t>(rot_frames) > avail) {
      out.warnings.push_back("header promises " + std::to_string(rot_frames) +
                             " rotation frames but the rotation section holds " +
                             std::to_string(avail) + "; reading those");
      rot_frames = static_cast<std::int64_t>(avail);
    }
    if (frame_bytes == 0) frames = rot_frames / rot.ratio;
  }
  for (const auto& w : out.warnings) log::get("motion")->warn("{}: {}", name, w);
  if (!options.read_points) {
    out.points.resize(frames, 0);
    out.rotations.resize(rot_frames, 0);
    return out;
  }

  out.rotations.resize(rot_frames, 16 * rot.segments);
  out.rotation_reliability.resize(rot_frames, rot.segments);
  out.rotation_valid.resize(rot_frames, rot.segments);
  for (std::int64_t t = 0; t < rot_frames; ++t) {
    const std::uint8_t* f =
        b.data() + rot.start + static_cast<std::uint64_t>(t) * rot.frame_bytes();
    for (int s = 0; s < rot.segments; ++s) {
      const std::uint8_t* q = f + static_cast<std::uint64_t>(s) * 17 * 4;
      bool finite = true;
      for (int k = 0; k < 16; ++k) {
        const double v = b.decode_f32(q + 4 * k);
        finite = finite && std::isfinite(v);
        out.rotations(t, 16 * s + k) = v;
      }
      const float reliability = b.decode_f32(q + 64);
      const bool ok = finite && std::isfinite(reliability) && reliability >= 0.0f;
      out.rotation_valid(t, s) = ok ? 1 : 0;
      out.rotation_reliability(t, s) = ok ? reliability : -1.0f;
    }
  }

  out.points.resize(frames, 3 * points);
  out.residuals.resize(frames, points);
  out.valid.resize(frames, points);
  const double scale = std::abs(out.point_scale);
  const std::uint8_t* base = b.data() + dstart;
  for (std::int64_t t = 0; t < frames; ++t) {
    const std::uint8_t* f = base + static_cast<std::uint64_t>(t) * frame_bytes;
    for (int m = 0; m < points; ++m) {
      const std::uint8_t* q = f + static_cast<std::uint64_t>(m) * 4 * elem;
      double xyz[3];
      double w = 0.0;
      if (out.float_storage) {
        for (int a = 0; a < 3; ++a) xyz[a] = b.decode_f32(q + 4 * a);
        w = b.decode_f32(q + 12);
      } else {
        for (int a = 0; a < 3; ++a) {
          xyz[a] = static_cast<std::int16_t>(b.decode_u16(q + 2 * a)) * out.point_scale;
        }
        w = static_cast<std::int16_t>(b.decode_u16(q + 6));
      }
      for (int a = 0; a < 3; ++a) out.points(t, 3 * m + a) = xyz[a];
      const bool ok = w >= 0.0 && std::isfinite(xyz[0] + xyz[1] + xyz[2]);
      out.valid(t, m) = ok ? 1 : 0;
      // Float files store the 16-bit word as a float; a corrupt one can be any float, and
      // converting one outside int's range is undefined (found by tests/fuzz).
      const int word = std::isfinite(w) ? static_cast<int>(std::clamp(w, -32768.0, 65535.0)) : -1;
      out.residuals(t, m) = ok ? static_cast<float>((word & 0xff) * scale) : -1.0f;
    }
  }
  return out;
}

C3dFile read_c3d(const std::filesystem::path& path, const C3dReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open " + path.string());
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::size_t>(in.tellg());
  in.seekg(0);
  std::vector<std::uint8_t> bytes(size);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (!in) throw Error("cannot read " + path.string());
  return parse_c3d(bytes, path.string(), options);
}

// ---------------------------------------------------------------------------------------------
// Writer (Intel, float storage).

namespace {

struct ParamWriter {
  std::vector<std::uint8_t> bytes;
  void u8(int v) { bytes.push_back(static_cast<std::uint8_t>(v)); }
  void i16(int v) {
    const auto u = static_cast<std::uint16_t>(v);
    bytes.push_back(static_cast<std::uint8_t>(u & 0xff));
    bytes.push_back(static_cast<std::uint8_t>(u >> 8));
  }
  void f32(float f) {
    const auto u = std::bit_cast<std::uint32_t>(f);
    for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<std::uint8_t>(u >> (8 * i)));
  }
  void group(int id, const std::string& name) {
    u8(static_cast<int>(name.size()));
    u8(-id);
    bytes.insert(bytes.end(), name.begin(), name.end());
    i16(3);  // offset to next: this word + desc length byte
    u8(0);
  }
  // Returns the byte offset of the first data element within `bytes`.
  std::size_t param(int id, const std::string& name, int type, const std::vector<int>& dims,
                    const std::vector<std::uint8_t>& data) {
    u8(static_cast<int>(name.size()));
    u8(id);
    bytes.insert(bytes.end(), name.begin(), name.end());
    i16(static_cast<int>(2 + 1 + 1 + dims.size() + data.size() + 1));
    u8(type);
    u8(static_cast<int>(dims.size()));
    for (int d : dims) u8(d);
    const std::size_t at = bytes.size();
    bytes.insert(bytes.end(), data.begin(), data.end());
    u8(0);
    return at;
  }
};

std::vector<std::uint8_t> le16(std::initializer_list<int> v) {
  std::vector<std::uint8_t> out;
  for (int x : v) {
    out.push_back(static_cast<std::uint8_t>(x & 0xff));
    out.push_back(static_cast<std::uint8_t>((x >> 8) & 0xff));
  }
  return out;
}

std::vector<std::uint8_t> lef(float f) {
  const auto u = std::bit_cast<std::uint32_t>(f);
  return {static_cast<std::uint8_t>(u), static_cast<std::uint8_t>(u >> 8),
          static_cast<std::uint8_t>(u >> 16), static_cast<std::uint8_t>(u >> 24)};
}

}  // namespace

C3dWriter::C3dWriter(const std::filesystem::path& path, std::vector<std::string> labels,
                     double rate, std::string units)
    : path_(path), markers_(labels.size()) {
  if (labels.size() > 65535) throw Error("C3dWriter: more than 65535 markers");
  if (!(rate > 0.0) || !std::isfinite(rate)) throw Error("C3dWriter: rate must be positive");
  std::size_t len = 1;
  for (auto& l : labels) len = std::max(len, l.size());
  if (len > 255) throw Error("C3dWriter: label longer than 255 characters");

  ParamWriter pw;
  pw.group(1, "POINT");
  pw.param(1, "USED", 2, {}, le16({static_cast<int>(labels.size())}));
  pw.param(1, "SCALE", 4, {}, lef(-1.0f));
  pw.param(1, "RATE", 4, {}, lef(static_cast<float>(rate)));
  const std::size_t frames_at = pw.param(1, "FRAMES", 2, {}, le16({0}));
  const std::size_t data_start_at = pw.param(1, "DATA_START", 2, {}, le16({0}));
  {
    std::vector<std::uint8_t> u(units.begin(), units.end());
    pw.param(1, "UNITS", -1, {static_cast<int>(std::max<std::size_t>(u.size(), 1))},
             u.empty() ? std::vector<std::uint8_t>{' '} : u);
  }
  // Labels in chunks of 255 (LABELS, LABELS2, ...): a dimension is one byte.
  for (std::size_t start = 0, k = 1; start < labels.size() || k == 1; start += 255, ++k) {
    const std::size_t n = std::min<std::size_t>(255, labels.size() - start);
    std::vector<std::uint8_t> d;
    for (std::size_t i = 0; i < n; ++i) {
      std::string s = labels[start + i];
      s.resize(len, ' ');
      d.insert(d.end(), s.begin(), s.end());
    }
    pw.param(1, k == 1 ? "LABELS" : "LABELS" + std::to_string(k), -1,
             {static_cast<int>(len), static_cast<int>(n)}, d);
    if (labels.empty()) break;
  }
  pw.group(2, "ANALOG");
  pw.param(2, "USED", 2, {}, le16({0}));
  pw.param(2, "RATE", 4, {}, lef(static_cast<float>(rate)));
  pw.group(3, "TRIAL");
  pw.param(3, "ACTUAL_START_FIELD", 2, {2}, le16({1, 0}));
  const std::size_t trial_at = pw.param(3, "ACTUAL_END_FIELD", 2, {2}, le16({0, 0}));
  // Terminate: the last entry's "next" is 0. Simplest: an empty-name entry.
  pw.u8(0);
  pw.u8(0);

  const std::size_t param_bytes = 4 + pw.bytes.size();
  const std::size_t param_blocks = (param_bytes + kBlock - 1) / kBlock;
  const int data_block = static_cast<int>(2 + param_blocks);
  // Patch DATA_START now that the size is known.
  pw.bytes[data_start_at] = static_cast<std::uint8_t>(data_block & 0xff);
  pw.bytes[data_start_at + 1] = static_cast<std::uint8_t>(data_block >> 8);

  std::vector<std::uint8_t> header(kBlock, 0);
  header[0] = 2;
  header[1] = 0x50;
  auto put16 = [&](std::size_t at, int v) {
    header[at] = static_cast<std::uint8_t>(v & 0xff);
    header[at + 1] = static_cast<std::uint8_t>((v >> 8) & 0xff);
  };
  auto putf = [&](std::size_t at, float f) {
    const auto u = std::bit_cast<std::uint32_t>(f);
    for (int i = 0; i < 4; ++i)
      header[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(u >> (8 * i));
  };
  put16(2, static_cast<int>(labels.size()));
  put16(4, 0);
  put16(6, 1);
  put16(8, 0);
  put16(10, 10);
  putf(12, -1.0f);
  put16(16, data_block);
  put16(18, 0);
  putf(20, static_cast<float>(rate));

  std::vector<std::uint8_t> params(param_blocks * kBlock, 0);
  params[0] = 1;
  params[1] = 0x50;
  params[2] = static_cast<std::uint8_t>(param_blocks);
  params[3] = 84;
  std::copy(pw.bytes.begin(), pw.bytes.end(), params.begin() + 4);

  out_.open(path, std::ios::binary | std::ios::trunc);
  if (!out_) throw Error("cannot write " + path.string());
  out_.write(reinterpret_cast<const char*>(header.data()),
             static_cast<std::streamsize>(header.size()));
  out_.write(reinterpret_cast<const char*>(params.data()),
             static_cast<std::streamsize>(params.size()));
  if (!out_) throw Error("write failed: " + path.string());
  header_last_frame_ = 8;
  point_frames_ = static_cast<std::streamoff>(kBlock + 4 + frames_at);
  trial_end_ = static_cast<std::streamoff>(kBlock + 4 + trial_at);
  buf_.resize(4 * markers_);
}

C3dWriter::~C3dWriter() {
  try {
    finish();
  } catch (const std::exception& e) {
    log::get("motion")->error("C3dWriter: {}", e.what());
  }
}

void C3dWriter::append(std::span<const double> xyz, std::span<const std::uint8_t> valid,
                       std::span<const float> residuals) {
  if (finished_) throw Error("C3dWriter: append after finish");
  if (xyz.size() != 3 * markers_ || (!valid.empty() && valid.size() != markers_) ||
      (!residuals.empty() && residuals.size() != markers_)) {
    throw Error("C3dWriter: frame size does not match the marker count");
  }
  for (std::size_t m = 0; m < markers_; ++m) {
    const bool ok = valid.empty() || valid[m];
    for (int a = 0; a < 3; ++a) {
      buf_[4 * m + static_cast<std::size_t>(a)] =
          ok ? static_cast<float>(xyz[3 * m + static_cast<std::size_t>(a)]) : 0.0f;
    }
    // Residual word as a float: low byte = residual / |scale| (scale 1 here), clamped.
    const float r = residuals.empty() ? 0.0f : std::clamp(residuals[m], 0.0f, 255.0f);
    buf_[4 * m + 3] = ok ? std::round(r) : -1.0f;
  }
  // Host is little-endian (x86/arm Debian); write the IEEE floats as they are.
  static_assert(std::endian::native == std::endian::little);
  out_.write(reinterpret_cast<const char*>(buf_.data()),
             static_cast<std::streamsize>(buf_.size() * sizeof(float)));
  if (!out_) throw Error("write failed: " + path_.string());
  ++frames_;
}

void C3dWriter::flush() {
  if (!finished_) out_.flush();
}

void C3dWriter::finish() {
  if (finished_) return;
  finished_ = true;
  // Header last frame and POINT:FRAMES are 16-bit; past 65535 readers use TRIAL:ACTUAL_END_FIELD.
  const std::int64_t last = frames_;
  const int last16 = static_cast<int>(std::min<std::int64_t>(last, 65535));
  auto patch16 = [&](std::streamoff at, int v) {
    const char b[2] = {static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff)};
    out_.seekp(at);
    out_.write(b, 2);
  };
  patch16(header_last_frame_, last16);
  patch16(point_frames_, last16);
  patch16(trial_end_, static_cast<int>(last & 0xffff));
  patch16(trial_end_ + 2, static_cast<int>((last >> 16) & 0xffff));
  out_.close();
  if (out_.fail()) throw Error("write failed: " + path_.string());
}

void write_c3d(const std::filesystem::path& path, const C3dFile& file) {
  C3dWriter w(path, file.labels, file.rate, file.units);
  const auto n = static_cast<std::size_t>(file.point_count());
  std::vector<std::uint8_t> valid(n);
  std::vector<float> res(n);
  for (int t = 0; t < file.frame_count(); ++t) {
    for (std::size_t m = 0; m < n; ++m) {
      const int mi = static_cast<int>(m);
      valid[m] = file.valid.size() ? file.valid(t, mi) : 1;
      res[m] = file.residuals.size() ? std::max(0.0f, file.residuals(t, mi)) : 0.0f;
    }
    w.append({file.points.data() + static_cast<std::ptrdiff_t>(t) * file.points.cols(),
              static_cast<std::size_t>(file.points.cols())},
             valid, res);
  }
  w.finish();
}

}  // namespace toonstage::motion
