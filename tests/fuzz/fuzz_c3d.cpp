// libFuzzer target: the C3D reader (core/motion/c3d.hpp, parse_c3d).
// Properties: malformed bytes are rejected only with a ParseError naming the input; an accepted
// file has consistent shapes (points frames x 3*labels, residuals and valid frames x labels,
// rotations frames x 16*segments) and the header-only read agrees with the full one on
// everything but the points and rotations themselves (their counts included).
#include <span>
#include <string>

#include "core/common/error.hpp"
#include "core/motion/c3d.hpp"
#include "tests/fuzz/fuzz_target.hpp"

TOONSTAGE_FUZZ_TARGET(c3d) {
  using toonstage::fuzz::check;
  const std::span<const std::uint8_t> bytes(data, size);
  toonstage::motion::C3dFile full;
  try {
    full = toonstage::motion::parse_c3d(bytes, "fuzz.c3d");
  } catch (const toonstage::ParseError& e) {
    toonstage::fuzz::check_located(e.what(), "fuzz.c3d");
    return 0;
  }
  const auto labels = static_cast<Eigen::Index>(full.labels.size());
  check(full.points.cols() == 3 * labels, "points columns != 3 * labels");
  check(full.residuals.rows() == full.points.rows() && full.valid.rows() == full.points.rows(),
        "residuals/valid rows != frames");
  check(full.residuals.cols() == labels && full.valid.cols() == labels,
        "residuals/valid columns != labels");
  const auto segments = static_cast<Eigen::Index>(full.rotation_labels.size());
  check(full.rotations.cols() == 16 * segments, "rotations columns != 16 * segments");
  check(full.rotation_reliability.rows() == full.rotations.rows() &&
            full.rotation_valid.rows() == full.rotations.rows() &&
            full.rotation_reliability.cols() == segments && full.rotation_valid.cols() == segments,
        "rotation reliability/valid shapes");
  for (const auto& p : full.parameters) {
    check(p.offset < size, "parameter offset outside the file");
    (void)full.parameter(p.group, p.name);
  }
  (void)full.label_index("LFHD");

  toonstage::motion::C3dReadOptions header_only;
  header_only.read_points = false;
  toonstage::motion::C3dFile head;
  try {
    head = toonstage::motion::parse_c3d(bytes, "fuzz.c3d", header_only);
  } catch (const toonstage::ParseError& e) {
    throw toonstage::fuzz::PropertyViolation(
        std::string("header-only read fails on a file the full read accepts: ") + e.what());
  }
  check(head.labels == full.labels && head.parameters.size() == full.parameters.size() &&
            head.frame_count() == full.frame_count() &&
            head.rotation_labels == full.rotation_labels &&
            head.rotation_frame_count() == full.rotation_frame_count(),
        "header-only read disagrees with the full read");
  return 0;
}
