#include "core/motion/bvh.hpp"

#include "core/common/error.hpp"
#include "core/common/log.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <sstream>

namespace toonstage::motion {

namespace {

constexpr int kMaxJoints = 100000;
constexpr int kMaxDepth = 1000;

// A cursor over BVH text that knows its line number.
class Cursor {
 public:
  Cursor(std::string_view text, const std::string& name) : s_(text), name_(name) {}

  [[noreturn]] void fail(const std::string& msg) const {
    throw ParseError(name_, ParseError::AtLine{line_}, msg);
  }
  [[noreturn]] void fail_at(std::size_t line, const std::string& msg) const {
    throw ParseError(name_, ParseError::AtLine{line}, msg);
  }

  void skip_space() {
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c == '\n') {
        ++line_;
      } else if (c != ' ' && c != '\t' && c != '\r' && c != '\f' && c != '\v') {
        break;
      }
      ++pos_;
    }
  }
  bool at_end() {
    skip_space();
    return pos_ >= s_.size();
  }
  std::string_view token() {
    skip_space();
    const std::size_t start = pos_;
    while (pos_ < s_.size() && !std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    return s_.substr(start, pos_ - start);
  }
  std::string_view peek() {
    const std::size_t p = pos_;
    const std::size_t l = line_;
    const std::string_view t = token();
    pos_ = p;
    line_ = l;
    return t;
  }
  // The rest of the current line, trimmed (joint names may contain spaces).
  std::string_view rest_of_line() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\t')) ++pos_;
    const std::size_t start = pos_;
    while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
    std::string_view r = s_.substr(start, pos_ - start);
    while (!r.empty() && std::isspace(static_cast<unsigned char>(r.back()))) r.remove_suffix(1);
    return r;
  }
  void expect(std::string_view want) {
    const std::string_view t = token();
    if (t != want) {
      fail("expected '" + std::string(want) + "', found " +
           (t.empty() ? std::string("end of file") : "'" + std::string(t) + "'"));
    }
  }
  double number() {
    const std::string_view t = token();
    if (t.empty()) fail("expected a number, found end of file");
    return parse_number(t, line_);
  }
  double parse_number(std::string_view t, std::size_t line) const {
    std::string_view v = t;
    if (!v.empty() && v.front() == '+') v.remove_prefix(1);
    double d = 0.0;
    const auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), d);
    if (ec != std::errc() || ptr != v.data() + v.size() || !std::isfinite(d)) {
      fail_at(line, "not a finite number: '" + std::string(t.substr(0, 40)) + "'");
    }
    return d;
  }
  long long integer() {
    const std::string_view t = token();
    long long v = 0;
    const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec != std::errc() || ptr != t.data() + t.size()) {
      fail("expected an integer, found '" + std::string(t.substr(0, 40)) + "'");
    }
    return v;
  }
  std::size_t line() const { return line_; }
  std::size_t pos() const { return pos_; }
  std::size_t size() const { return s_.size(); }
  std::string_view text() const { return s_; }
  void set(std::size_t pos, std::size_t line) {
    pos_ = pos;
    line_ = line;
  }

 private:
  std::string_view s_;
  const std::string& name_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
};

bool parse_channel(std::string_view t, Channel& c) {
  static constexpr std::pair<std::string_view, Channel> kNames[] = {
      {"Xposition", Channel::kXposition}, {"Yposition", Channel::kYposition},
      {"Zposition", Channel::kZposition}, {"Xrotation", Channel::kXrotation},
      {"Yrotation", Channel::kYrotation}, {"Zrotation", Channel::kZrotation}};
  for (const auto& [name, ch] : kNames) {
    // Case-insensitive: some exporters write "XPOSITION" or "xrotation".
    if (t.size() == name.size() && std::equal(t.begin(), t.end(), name.begin(), [](char a, char b) {
          return std::tolower(static_cast<unsigned char>(a)) ==
                 std::tolower(static_cast<unsigned char>(b));
        })) {
      c = ch;
      return true;
    }
  }
  return false;
}

void parse_joint(Cursor& cur, Skeleton& sk, const std::string& name, int parent, int depth) {
  if (depth > kMaxDepth) cur.fail("hierarchy nested deeper than " + std::to_string(kMaxDepth));
  if (sk.size() >= kMaxJoints) cur.fail("more than " + std::to_string(kMaxJoints) + " joints");
  cur.expect("{");
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<Channel> channels;
  bool have_offset = false;
  int self = -1;
  auto ensure_added = [&] {
    if (self < 0) self = sk.add_joint(name, parent, offset, channels);
  };
  for (;;) {
    const std::size_t line = cur.line();
    const std::string_view t = cur.token();
    if (t.empty()) cur.fail("end of file inside joint '" + name + "' (missing '}')");
    if (t == "OFFSET") {
      if (self >= 0) cur.fail("OFFSET of '" + name + "' after its children");
      for (int a = 0; a < 3; ++a) offset[a] = cur.number();
      have_offset = true;
    } else if (t == "CHANNELS") {
      if (self >= 0) cur.fail("CHANNELS of '" + name + "' after its children");
      const long long n = cur.integer();
      if (n < 0 || n > 6) cur.fail("CHANNELS count must be 0..6, found " + std::to_string(n));
      channels.clear();
      for (long long i = 0; i < n; ++i) {
        const std::string_view cn = cur.token();
        Channel c{};
        if (!parse_channel(cn, c))
          cur.fail("unknown channel '" + std::string(cn.substr(0, 40)) + "'");
        channels.push_back(c);
      }
    } else if (t == "JOINT") {
      if (!have_offset) cur.fail_at(line, "joint '" + name + "' has no OFFSET");
      ensure_added();
      const std::string child(cur.rest_of_line());
      if (child.empty()) cur.fail("JOINT without a name");
      parse_joint(cur, sk, child, self, depth + 1);
    } else if (t == "End") {
      if (!have_offset) cur.fail_at(line, "joint '" + name + "' has no OFFSET");
      ensure_added();
      cur.expect("Site");
      cur.expect("{");
      cur.expect("OFFSET");
      Eigen::Vector3d end;
      for (int a = 0; a < 3; ++a) end[a] = cur.number();
      cur.expect("}");
      sk.add_joint(name + "_End", self, end, {}, true);
    } else if (t == "}") {
      if (!have_offset) cur.fail_at(line, "joint '" + name + "' has no OFFSET");
      ensure_added();
      return;
    } else {
      cur.fail("unexpected '" + std::string(t.substr(0, 40)) + "' in joint '" + name + "'");
    }
  }
}

}  // namespace

MotionClip parse_bvh(std::string_view text, const std::string& name,
                     const BvhReadOptions& options) {
  Cursor cur(text, name);
  // A UTF-8 byte order mark is harmless; skip it.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") cur.set(3, 1);
  cur.expect("HIERARCHY");
  MotionClip clip;
  {
    const std::string_view t = cur.token();
    if (t != "ROOT") cur.fail("expected 'ROOT', found '" + std::string(t.substr(0, 40)) + "'");
    const std::string root(cur.rest_of_line());
    if (root.empty()) cur.fail("ROOT without a name");
    parse_joint(cur, clip.skeleton, root, -1, 0);
  }
  if (cur.peek() == "ROOT") cur.fail("more than one ROOT is not supported");
  cur.expect("MOTION");
  // "Frames:" and "Frame Time:" (some writers omit the space before the value).
  std::string_view t = cur.token();
  const std::size_t frames_line = cur.line();
  long long declared = 0;
  if (t == "Frames:") {
    declared = cur.integer();
  } else if (t.starts_with("Frames:")) {
    t.remove_prefix(7);
    const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), declared);
    if (ec != std::errc() || p != t.data() + t.size()) cur.fail("bad 'Frames:' value");
  } else {
    cur.fail("expected 'Frames:', found '" + std::string(t.substr(0, 40)) + "'");
  }
  if (declared < 0) cur.fail("negative frame count");
  cur.expect("Frame");
  t = cur.token();
  if (t == "Time:") {
    clip.frame_time = cur.number();
  } else if (t.starts_with("Time:")) {
    clip.frame_time = cur.parse_number(t.substr(5), cur.line());
  } else {
    cur.fail("expected 'Time:'");
  }
  // A frame time outside a microsecond .. an hour is a damaged file, not a capture: the rate
  // 1/frame_time and every time computed from it must stay meaningful downstream.
  if (!(clip.frame_time >= kMinFrameTime && clip.frame_time <= kMaxFrameTime)) {
    cur.fail("Frame Time must lie in [1e-6, 3600] seconds");
  }

  // Data: one frame per non-blank line after the Frame Time line.
  const auto channels = static_cast<std::size_t>(clip.skeleton.channel_count());
  std::vector<double> values;
  // Never trust the declared count for allocation: each value takes at least 2 bytes.
  const std::size_t remaining = cur.size() - cur.pos();
  const std::size_t cap_frames = channels == 0 ? 0 : remaining / (2 * channels) + 1;
  values.reserve(std::min<std::size_t>(static_cast<std::size_t>(declared), cap_frames) * channels);
  std::string_view rest = text.substr(cur.pos());
  std::size_t line = cur.line();
  // Finish the Frame Time line.
  std::size_t nl = rest.find('\n');
  rest = nl == std::string_view::npos ? std::string_view{} : rest.substr(nl + 1);
  ++line;
  long long frames = 0;
  long long lines = 0;  // every line after the Frame Time line, blank or not
  while (!rest.empty()) {
    ++lines;
    nl = rest.find('\n');
    std::string_view l = rest.substr(0, nl);
    rest = nl == std::string_view::npos ? std::string_view{} : rest.substr(nl + 1);
    std::size_t count = 0;
    std::size_t i = 0;
    while (i < l.size()) {
      while (i < l.size() && std::isspace(static_cast<unsigned char>(l[i]))) ++i;
      if (i >= l.size()) break;
      std::size_t j = i;
      while (j < l.size() && !std::isspace(static_cast<unsigned char>(l[j]))) ++j;
      if (count >= channels) {
        cur.fail_at(line, "more than " + std::to_string(channels) + " values on a frame line");
      }
      values.push_back(cur.parse_number(l.substr(i, j - i), line));
      ++count;
      i = j;
    }
    if (count > 0) {
      if (count != channels) {
        cur.fail_at(line, "frame " + std::to_string(frames) + " has " + std::to_string(count) +
                              " values, expected " + std::to_string(channels));
      }
      ++frames;
      if (frames > declared && !options.trust_data_lines) {
        cur.fail_at(line, "more frame lines than 'Frames: " + std::to_string(declared) + "'");
      }
    }
    ++line;
  }
  if (channels == 0) {
    // No values to count: each frame is one (empty) line, and "Frames:" may not claim more
    // frames than the file has lines (it would size the clip and every loop over its frames).
    frames = declared;
    if (declared > lines) {
      if (!options.trust_data_lines) {
        cur.fail_at(frames_line, "'Frames: " + std::to_string(declared) +
                                     "' but the skeleton has no channels and only " +
                                     std::to_string(lines) + " frame lines follow");
      }
      frames = lines;
    }
  }
  if (frames != declared) {
    if (!options.trust_data_lines) {
      cur.fail_at(line, "file ends after " + std::to_string(frames) + " of " +
                            std::to_string(declared) + " frames");
    }
    log::get("motion")->warn("{}: 'Frames: {}' but {} data lines; using the data", name, declared,
                             frames);
  }
  clip.channels.resize(frames, static_cast<Eigen::Index>(channels));
  if (!values.empty())
    std::memcpy(clip.channels.data(), values.data(), values.size() * sizeof(double));
  return clip;
}

MotionClip read_bvh(const std::filesystem::path& path, const BvhReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open " + path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_bvh(ss.str(), path.string(), options);
}

namespace {

void append_number(std::string& out, double v, int decimals) {
  char buf[64];
  if (v == 0.0) v = 0.0;  // no "-0"
  std::to_chars_result r{};
  if (decimals < 0) {
    r = std::to_chars(buf, buf + sizeof buf, v);
  } else {
    r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  }
  out.append(buf, r.ptr);
}

std::vector<int> depth_first(const Skeleton& sk) {
  std::vector<int> order;
  order.reserve(static_cast<std::size_t>(sk.size()));
  std::vector<int> stack;
  if (sk.size() > 0) stack.push_back(0);
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    order.push_back(j);
    const auto& ch = sk.joint(j).children;
    for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
  }
  return order;
}

void write_hierarchy(std::string& out, const Skeleton& sk, const BvhWriteOptions& o) {
  if (sk.size() == 0) throw Error("write_bvh: empty skeleton");
  const std::string unit = o.tabs ? "\t" : "  ";
  auto indent = [&](int d) {
    for (int i = 0; i < d; ++i) out += unit;
  };
  auto offset = [&](const Eigen::Vector3d& v, int d) {
    indent(d);
    out += "OFFSET";
    for (int a = 0; a < 3; ++a) {
      out += ' ';
      append_number(out, v[a], o.decimals);
    }
    out += '\n';
  };
  out += "HIERARCHY\n";
  auto rec = [&](auto&& self, int j, int d) -> void {
    const Joint& jt = sk.joint(j);
    indent(d);
    if (jt.is_end_site) {
      out += "End Site\n";
    } else {
      out += (d == 0 ? "ROOT " : "JOINT ") + jt.name + "\n";
    }
    indent(d);
    out += "{\n";
    offset(jt.offset, d + 1);
    if (!jt.is_end_site) {
      indent(d + 1);
      out += "CHANNELS " + std::to_string(jt.channels.size());
      for (Channel c : jt.channels) {
        out += ' ';
        out += channel_name(c);
      }
      out += '\n';
      for (int c : jt.children) self(self, c, d + 1);
    }
    indent(d);
    out += "}\n";
  };
  rec(rec, 0, 0);
}

void append_frame(std::string& out, const Skeleton& sk, const std::vector<int>& order,
                  std::span<const double> frame, int decimals) {
  bool first = true;
  for (int j : order) {
    const Joint& jt = sk.joint(j);
    for (std::size_t c = 0; c < jt.channels.size(); ++c) {
      if (!first) out += ' ';
      first = false;
      append_number(out, frame[static_cast<std::size_t>(jt.first_channel) + c], decimals);
    }
  }
  out += '\n';
}

void check_writable(const Skeleton& sk) {
  for (const Joint& j : sk.joints()) {
    if (j.is_end_site && !j.children.empty()) {
      throw Error("write_bvh: end site '" + j.name + "' has children");
    }
    if (j.is_end_site && !j.channels.empty()) {
      throw Error("write_bvh: end site '" + j.name + "' has channels");
    }
    if (j.channels.size() > 6) throw Error("write_bvh: joint '" + j.name + "' has > 6 channels");
  }
}

}  // namespace

std::string to_bvh_string(const MotionClip& clip, const BvhWriteOptions& options) {
  check_writable(clip.skeleton);
  std::string out;
  write_hierarchy(out, clip.skeleton, options);
  out += "MOTION\nFrames: " + std::to_string(clip.frame_count()) + "\nFrame Time: ";
  append_number(out, clip.frame_time, -1);
  out += '\n';
  const std::vector<int> order = depth_first(clip.skeleton);
  for (int t = 0; t < clip.frame_count(); ++t) {
    append_frame(out, clip.skeleton, order, clip.frame(t), options.decimals);
  }
  return out;
}

void write_bvh(const std::filesystem::path& path, const MotionClip& clip,
               const BvhWriteOptions& options) {
  const std::string text = to_bvh_string(clip, options);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error("cannot write " + path.string());
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!out) throw Error("write failed: " + path.string());
}

BvhWriter::BvhWriter(const std::filesystem::path& path, const Skeleton& skeleton, double frame_time,
                     const BvhWriteOptions& options)
    : path_(path), skeleton_(skeleton), options_(options) {
  check_writable(skeleton_);
  if (!(frame_time >= kMinFrameTime && frame_time <= kMaxFrameTime)) {
    throw Error("BvhWriter: frame time must lie in [1e-6, 3600] seconds");
  }
  out_.open(path, std::ios::binary | std::ios::trunc);
  if (!out_) throw Error("cannot write " + path.string());
  std::string header;
  write_hierarchy(header, skeleton_, options_);
  header += "MOTION\nFrames: ";
  out_.write(header.data(), static_cast<std::streamsize>(header.size()));
  count_pos_ = out_.tellp();
  // Room for any 64-bit count; trailing spaces are ignored by readers.
  const std::string placeholder = "0                   \nFrame Time: ";
  out_.write(placeholder.data(), static_cast<std::streamsize>(placeholder.size()));
  std::string ft;
  append_number(ft, frame_time, -1);
  ft += '\n';
  out_.write(ft.data(), static_cast<std::streamsize>(ft.size()));
  order_ = depth_first(skeleton_);
  if (!out_) throw Error("write failed: " + path.string());
}

BvhWriter::~BvhWriter() {
  try {
    finish();
  } catch (const std::exception& e) {
    log::get("motion")->error("BvhWriter: {}", e.what());
  }
}

void BvhWriter::append(std::span<const double> frame) {
  if (finished_) throw Error("BvhWriter: append after finish");
  if (frame.size() != static_cast<std::size_t>(skeleton_.channel_count())) {
    throw Error("BvhWriter: frame has " + std::to_string(frame.size()) + " values, expected " +
                std::to_string(skeleton_.channel_count()));
  }
  line_.clear();
  append_frame(line_, skeleton_, order_, frame, options_.decimals);
  out_.write(line_.data(), static_cast<std::streamsize>(line_.size()));
  if (!out_) throw Error("write failed: " + path_.string());
  ++frames_;
}

void BvhWriter::flush() {
  if (!finished_) out_.flush();
}

void BvhWriter::finish() {
  if (finished_) return;
  finished_ = true;
  out_.seekp(count_pos_);
  const std::string n = std::to_string(frames_);
  out_.write(n.data(), static_cast<std::streamsize>(n.size()));
  out_.close();
  if (out_.fail()) throw Error("write failed: " + path_.string());
}

Skeleton stretchable_skeleton(const Skeleton& skeleton) {
  Skeleton out;
  for (const Joint& j : skeleton.joints()) {
    if (j.is_end_site) {
      out.add_joint(j.name, j.parent, j.offset, {}, true);
      continue;
    }
    std::vector<Channel> ch = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
    for (Channel c : j.channels) {
      if (is_rotation(c)) ch.push_back(c);
    }
    out.add_joint(j.name, j.parent, Eigen::Vector3d::Zero(), std::move(ch));
  }
  return out;
}

void stretched_frame(const Skeleton& source, std::span<const double> source_frame,
                     const Skeleton& stretchable, const Eigen::MatrixX3d& positions,
                     std::span<double> out) {
  if (stretchable.size() != source.size() || positions.rows() != source.size() ||
      out.size() != static_cast<std::size_t>(stretchable.channel_count()) ||
      source_frame.size() != static_cast<std::size_t>(source.channel_count())) {
    throw std::invalid_argument("stretched_frame: sizes do not match");
  }
  // Global rotations of the source pose (position channels do not rotate).
  std::vector<Eigen::Matrix3d> rot(static_cast<std::size_t>(source.size()));
  for (int j = 0; j < source.size(); ++j) {
    const Joint& sj = source.joint(j);
    Eigen::Matrix3d local = Eigen::Matrix3d::Identity();
    for (std::size_t c = 0; c < sj.channels.size(); ++c) {
      if (is_rotation(sj.channels[c])) {
        local = local * axis_rotation(channel_axis(sj.channels[c]),
                                      source_frame[static_cast<std::size_t>(sj.first_channel) + c]);
      }
    }
    const auto ju = static_cast<std::size_t>(j);
    rot[ju] = sj.parent < 0 ? local : rot[static_cast<std::size_t>(sj.parent)] * local;
    const Joint& tj = stretchable.joint(j);
    if (tj.is_end_site) continue;
    Eigen::Vector3d local_pos = positions.row(j).transpose();
    if (sj.parent >= 0) {
      local_pos = rot[static_cast<std::size_t>(sj.parent)].transpose() *
                  (local_pos - positions.row(sj.parent).transpose());
    }
    const auto base = static_cast<std::size_t>(tj.first_channel);
    for (int a = 0; a < 3; ++a) out[base + static_cast<std::size_t>(a)] = local_pos[a];
    std::size_t k = 3;
    for (std::size_t c = 0; c < sj.channels.size(); ++c) {
      if (is_rotation(sj.channels[c])) {
        out[base + k++] = source_frame[static_cast<std::size_t>(sj.first_channel) + c];
      }
    }
  }
}

}  // namespace toonstage::motion
