#include "core/surface/retarget.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace toonstage::surface {
namespace {

// Unit rest direction of the bone from j to its first child with a non-zero offset, if any.
bool rest_direction(const motion::Skeleton& s, const Eigen::MatrixX3d& rest, int j,
                    Eigen::Vector3d& d) {
  for (int c : s.joint(j).children) {
    const Eigen::Vector3d v = (rest.row(c) - rest.row(j)).transpose();
    if (v.norm() > 1e-9) {
      d = v.normalized();
      return true;
    }
  }
  return false;
}

double hip_height(const Eigen::MatrixX3d& rest) {
  return rest(0, 1) - rest.col(1).minCoeff();
}

}  // namespace

motion::MotionClip retarget(const motion::MotionClip& source, const motion::Skeleton& target,
                            const RetargetOptions& options, RetargetReport* report) {
  const motion::Skeleton& src = source.skeleton;
  const int nt = target.size();
  std::vector<int> match(static_cast<std::size_t>(nt), -1);
  int matched = 0;
  for (int j = 0; j < nt; ++j) {
    if (target.joint(j).is_end_site) continue;
    match[static_cast<std::size_t>(j)] = src.find(target.joint(j).name);
    if (match[static_cast<std::size_t>(j)] >= 0) ++matched;
  }
  if (matched == 0) throw std::invalid_argument("retarget: no joint name in common");
  // Channel layout of each target joint: three rotation axes in order, and the root's positions.
  std::vector<std::array<int, 3>> axes(static_cast<std::size_t>(nt));
  std::vector<std::array<int, 3>> rot_index(static_cast<std::size_t>(nt));
  for (int j = 0; j < nt; ++j) {
    const auto& jt = target.joint(j);
    if (jt.is_end_site || jt.channels.empty()) continue;
    int r = 0;
    for (std::size_t c = 0; c < jt.channels.size(); ++c) {
      if (!motion::is_rotation(jt.channels[c])) continue;
      if (r == 3) throw std::invalid_argument("retarget: joint " + jt.name + " has > 3 rotations");
      axes[static_cast<std::size_t>(j)][static_cast<std::size_t>(r)] =
          motion::channel_axis(jt.channels[c]);
      rot_index[static_cast<std::size_t>(j)][static_cast<std::size_t>(r)] =
          jt.first_channel + static_cast<int>(c);
      ++r;
    }
    const auto& a = axes[static_cast<std::size_t>(j)];
    if (r != 3 || a[0] == a[1] || a[1] == a[2] || a[0] == a[2]) {
      throw std::invalid_argument("retarget: joint " + jt.name +
                                  " needs three rotation channels about distinct axes");
    }
  }
  const Eigen::MatrixX3d rest_s = motion::rest_positions(src);
  const Eigen::MatrixX3d rest_t = motion::rest_positions(target);
  // Rest corrections Q_j: turn the target's rest bone onto the source's.
  std::vector<Eigen::Matrix3d> Q(static_cast<std::size_t>(nt), Eigen::Matrix3d::Identity());
  for (int j = 0; j < nt; ++j) {
    const int s = match[static_cast<std::size_t>(j)];
    Eigen::Vector3d ds, dt;
    if (s >= 0 && rest_direction(src, rest_s, s, ds) && rest_direction(target, rest_t, j, dt)) {
      Q[static_cast<std::size_t>(j)] =
          Eigen::Quaterniond::FromTwoVectors(dt, ds).toRotationMatrix();
    }
  }
  double scale = options.translation_scale;
  if (scale <= 0) {
    const double hs = hip_height(rest_s), ht = hip_height(rest_t);
    scale = hs > 1e-9 ? ht / hs : 1.0;
  }
  motion::MotionClip out;
  out.skeleton = target;
  out.frame_time = source.frame_time;
  out.channels.setZero(source.frame_count(), target.channel_count());
  std::vector<Eigen::Affine3d> gs;
  std::vector<Eigen::Matrix3d> gt(static_cast<std::size_t>(nt));
  std::vector<Eigen::Vector3d> prev(static_cast<std::size_t>(nt), Eigen::Vector3d::Zero());
  for (int t = 0; t < source.frame_count(); ++t) {
    motion::forward_kinematics(src, source.frame(t), gs);
    for (int j = 0; j < nt; ++j) {
      const auto& jt = target.joint(j);
      const int s = match[static_cast<std::size_t>(j)];
      const Eigen::Matrix3d parent =
          jt.parent < 0 ? Eigen::Matrix3d::Identity() : gt[static_cast<std::size_t>(jt.parent)];
      gt[static_cast<std::size_t>(j)] =
          s >= 0 ? Eigen::Matrix3d(gs[static_cast<std::size_t>(s)].linear() *
                                   Q[static_cast<std::size_t>(j)])
                 : parent;
      if (jt.is_end_site || jt.channels.empty()) continue;
      const Eigen::Matrix3d local = parent.transpose() * gt[static_cast<std::size_t>(j)];
      const auto& a = axes[static_cast<std::size_t>(j)];
      Eigen::Vector3d e = local.eulerAngles(a[0], a[1], a[2]);
      // The other Euler solution of the same rotation; keep whichever is nearer the last frame
      // so the channels stay continuous.
      const double pi = std::numbers::pi;
      Eigen::Vector3d alt(e[0] - pi, pi - e[1], e[2] - pi);
      auto wrap_near = [&](Eigen::Vector3d v) {
        for (int k = 0; k < 3; ++k) {
          const double ref = prev[static_cast<std::size_t>(j)][k];
          v[k] -= 2 * pi * std::round((v[k] - ref) / (2 * pi));
        }
        return v;
      };
      e = wrap_near(e);
      alt = wrap_near(alt);
      if (t > 0 && (alt - prev[static_cast<std::size_t>(j)]).squaredNorm() <
                       (e - prev[static_cast<std::size_t>(j)]).squaredNorm()) {
        e = alt;
      } else if (t == 0 && alt.squaredNorm() < e.squaredNorm()) {
        e = alt;
      }
      prev[static_cast<std::size_t>(j)] = e;
      for (int k = 0; k < 3; ++k) {
        out.channels(t, rot_index[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)]) =
            e[k] * 180.0 / pi;
      }
    }
    // Root translation (position channels before any rotation add to OFFSET).
    const auto& root = target.joint(0);
    const Eigen::Vector3d p = scale * gs[0].translation() - root.offset;
    for (std::size_t c = 0; c < root.channels.size(); ++c) {
      if (motion::is_rotation(root.channels[c])) break;
      out.channels(t, root.first_channel + static_cast<int>(c)) =
          p[motion::channel_axis(root.channels[c])];
    }
  }
  if (report) {
    report->matched_joints = matched;
    report->translation_scale = scale;
  }
  return out;
}

}  // namespace toonstage::surface
