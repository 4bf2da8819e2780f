// toonstage markers: the marker trajectories of a C3D file as CSV, one row per frame and marker:
//   frame,time,label,x,y,z,valid
// `frame` is the file's frame number (from the header's first frame), `time` seconds since the
// first frame, x y z in the file's units (POINT:UNITS), empty when the point is invalid.
#include <charconv>
#include <cstdio>
#include <memory>
#include <string>

#include "core/common/error.hpp"
#include "core/motion/c3d.hpp"
#include "firmware-host/cli/command.hpp"

namespace mo = toonstage::motion;

namespace {

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + '"';
}

void append(std::string& line, double v) {
  // The data are single precision in the file: the shortest float form is exact and compact.
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, static_cast<float>(v));
  line.append(buf, r.ptr);
}

int run(const std::string& in, const std::string& out_path) {
  const mo::C3dFile c = mo::read_c3d(in);
  for (const auto& w : c.warnings)
    std::fprintf(stderr, "toonstage markers: %s: %s\n", in.c_str(), w.c_str());
  std::FILE* out = out_path == "-" ? stdout : std::fopen(out_path.c_str(), "wb");
  if (!out) throw toonstage::Error("cannot write " + out_path);
  std::string line = "frame,time,label,x,y,z,valid\n";
  std::fwrite(line.data(), 1, line.size(), out);
  std::vector<std::string> labels;
  for (const auto& l : c.labels) labels.push_back(csv_field(l));
  for (int t = 0; t < c.frame_count(); ++t) {
    const std::string frame = std::to_string(c.first_frame + t);
    char time[32];
    std::snprintf(time, sizeof time, "%.6f", c.rate > 0 ? t / c.rate : 0.0);
    for (int m = 0; m < c.point_count(); ++m) {
      line = frame;
      line += ',';
      line += time;
      line += ',';
      line += labels[static_cast<std::size_t>(m)];
      const bool ok = c.valid(t, m) != 0;
      for (int a = 0; a < 3; ++a) {
        line += ',';
        if (ok) append(line, c.points(t, 3 * m + a));
      }
      line += ok ? ",1\n" : ",0\n";
      std::fwrite(line.data(), 1, line.size(), out);
    }
  }
  const bool failed = std::ferror(out) != 0;
  if (out != stdout) {
    if (std::fclose(out) != 0 || failed) throw toonstage::Error("write failed: " + out_path);
  } else if (failed) {
    throw toonstage::Error("write failed: stdout");
  }
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "markers", "Marker trajectories of a C3D file as CSV (frame,time,label,x,y,z,valid)",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto in = std::make_shared<std::string>();
      auto out = std::make_shared<std::string>();
      sub.add_option("FILE", *in, "A .c3d file")->required();
      sub.add_option("-o,--output", *out, "CSV file to write ('-' for stdout)")->required();
      return [in, out] { return run(*in, *out); };
    });

}  // namespace
