#include "core/motion/skeleton.hpp"

#include <cassert>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace toonstage::motion {

const char* channel_name(Channel c) {
  switch (c) {
    case Channel::kXposition: return "Xposition";
    case Channel::kYposition: return "Yposition";
    case Channel::kZposition: return "Zposition";
    case Channel::kXrotation: return "Xrotation";
    case Channel::kYrotation: return "Yrotation";
    case Channel::kZrotation: return "Zrotation";
  }
  return "?";
}

bool is_rotation(Channel c) {
  return c == Channel::kXrotation || c == Channel::kYrotation || c == Channel::kZrotation;
}

int channel_axis(Channel c) {
  switch (c) {
    case Channel::kXposition:
    case Channel::kXrotation: return 0;
    case Channel::kYposition:
    case Channel::kYrotation: return 1;
    case Channel::kZposition:
    case Channel::kZrotation: return 2;
  }
  return 0;
}

int Skeleton::add_joint(std::string name, int parent, const Eigen::Vector3d& offset,
                        std::vector<Channel> channels, bool is_end_site) {
  if (parent >= size() || (parent < 0 && !joints_.empty())) {
    throw std::invalid_argument("Skeleton::add_joint: parent of '" + name + "' does not exist");
  }
  Joint j;
  j.name = std::move(name);
  j.parent = parent;
  j.offset = offset;
  j.channels = std::move(channels);
  j.first_channel = channel_count_;
  j.is_end_site = is_end_site;
  channel_count_ += static_cast<int>(j.channels.size());
  const int index = size();
  joints_.push_back(std::move(j));
  if (parent >= 0) joints_[static_cast<std::size_t>(parent)].children.push_back(index);
  return index;
}

int Skeleton::find(const std::string& name) const {
  for (int i = 0; i < size(); ++i) {
    if (joints_[static_cast<std::size_t>(i)].name == name) return i;
  }
  return -1;
}

std::vector<std::pair<int, int>> Skeleton::bones() const {
  std::vector<std::pair<int, int>> out;
  for (int i = 1; i < size(); ++i) out.emplace_back(joint(i).parent, i);
  return out;
}

std::vector<int> Skeleton::animated_joints() const {
  std::vector<int> out;
  for (int i = 0; i < size(); ++i) {
    if (!joint(i).is_end_site) out.push_back(i);
  }
  return out;
}

void Skeleton::renumber_channels() {
  channel_count_ = 0;
  for (auto& j : joints_) {
    j.first_channel = channel_count_;
    channel_count_ += static_cast<int>(j.channels.size());
  }
}

double wrap_near(double a, double ref) {
  // Within half a turn already (nearly always: the angles move a few degrees a frame): the same
  // answer as the rounding below, without its libm call (twice per angle of every joint and frame).
  const double d = ref - a;
  if (d > -180.0 && d < 180.0) return a;
  return a + 360.0 * std::round(d / 360.0);
}

namespace {

// One Tait–Bryan solution of R = R_i(α)·R_j(β)·R_k(γ) for distinct axes i, j, k, in radians, by
// three atan2 (Eigen's eulerAngles() also takes a sine and cosine, and this runs for every joint
// of every frame, twice on the live path). With s = +1 for a cyclic order (XYZ, YZX, ZXY) and −1
// otherwise: sin β = s·R(i,k), cos β·sin α = −s·R(j,k), cos β·cos α = R(k,k), cos β·sin γ =
// −s·R(i,j), cos β·cos γ = R(i,i). Near gimbal lock (cos β → 0) α and γ are no longer separable
// from those entries; Eigen's form, which derives γ from α, handles it.
Eigen::Vector3d tait_bryan(const Eigen::Matrix3d& R, int i, int j, int k) {
  const double s = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;
  const double ca_cb = R(k, k), sa_cb = -s * R(j, k);
  const double cb = std::sqrt(ca_cb * ca_cb + sa_cb * sa_cb);
  if (cb < 1e-6) return R.eulerAngles(i, j, k);
  return {std::atan2(sa_cb, ca_cb), std::atan2(s * R(i, k), cb), std::atan2(-s * R(i, j), R(i, i))};
}

}  // namespace

Eigen::Vector3d euler_nearest(const Eigen::Matrix3d& R, const int axes[3],
                              const Eigen::Vector3d& reference) {
  const Eigen::Vector3d e = tait_bryan(R, axes[0], axes[1], axes[2]) * (180.0 / std::numbers::pi);
  // The other Tait–Bryan solution of the same rotation (R_a(α+π)R_b(π−β)R_c(γ+π) = R for any
  // three distinct axes; the EulerNearest test checks all six orders).
  const Eigen::Vector3d e2(e[0] + 180.0, 180.0 - e[1], e[2] + 180.0);
  Eigen::Vector3d best = e;
  double best_d = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& c : {e, e2}) {
    Eigen::Vector3d w;
    for (int a = 0; a < 3; ++a) w[a] = wrap_near(c[a], reference[a]);
    const double d = (w - reference).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = w;
    }
  }
  return best;
}

Eigen::Matrix3d axis_rotation(int axis, double degrees) {
  // The elementary rotation written out (one sine and cosine): FK calls this three times per
  // joint and frame, and the general axis-angle formula cost most of an FK pass.
  const double r = degrees * std::numbers::pi / 180.0;
  const double s = std::sin(r), c = std::cos(r);
  Eigen::Matrix3d m;
  switch (axis) {
    case 0: m << 1, 0, 0, 0, c, -s, 0, s, c; break;
    case 1: m << c, 0, s, 0, 1, 0, -s, 0, c; break;
    default: m << c, -s, 0, s, c, 0, 0, 0, 1; break;
  }
  return m;
}

Eigen::Affine3d local_transform(const Skeleton& skeleton, int j, std::span<const double> frame) {
  const Joint& joint = skeleton.joint(j);
  Eigen::Affine3d m = Eigen::Affine3d::Identity();
  m.translation() = joint.offset;
  for (std::size_t c = 0; c < joint.channels.size(); ++c) {
    const auto index = static_cast<std::size_t>(joint.first_channel) + c;
    assert(index < frame.size());
    const double value = frame[index];
    const Channel ch = joint.channels[c];
    if (is_rotation(ch)) {
      m.linear() = m.linear() * axis_rotation(channel_axis(ch), value);
    } else {
      m.translation() += m.linear() * (value * Eigen::Vector3d::Unit(channel_axis(ch)));
    }
  }
  return m;
}

void forward_kinematics(const Skeleton& skeleton, std::span<const double> frame,
                        std::vector<Eigen::Affine3d>& global) {
  global.resize(static_cast<std::size_t>(skeleton.size()));
  for (int j = 0; j < skeleton.size(); ++j) {
    const Eigen::Affine3d local = local_transform(skeleton, j, frame);
    const int p = skeleton.joint(j).parent;
    global[static_cast<std::size_t>(j)] =
        p < 0 ? local : global[static_cast<std::size_t>(p)] * local;
  }
}

Eigen::Matrix3d local_rotation(const Skeleton& skeleton, int j, std::span<const double> frame) {
  const Joint& joint = skeleton.joint(j);
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (std::size_t c = 0; c < joint.channels.size(); ++c) {
    const Channel ch = joint.channels[c];
    if (!is_rotation(ch)) continue;
    r = r *
        axis_rotation(channel_axis(ch), frame[static_cast<std::size_t>(joint.first_channel) + c]);
  }
  return r;
}

void local_rotations(const Skeleton& skeleton, std::span<const double> frame,
                     std::vector<Eigen::Matrix3d>& out) {
  out.resize(static_cast<std::size_t>(skeleton.size()));
  for (int j = 0; j < skeleton.size(); ++j)
    out[static_cast<std::size_t>(j)] = local_rotation(skeleton, j, frame);
}

void forward_kinematics(const Skeleton& skeleton, std::span<const double> frame,
                        std::span<const Eigen::Matrix3d> local_rotations,
                        std::vector<Eigen::Affine3d>& global) {
  if (local_rotations.size() != static_cast<std::size_t>(skeleton.size()))
    throw std::invalid_argument("forward_kinematics: one local rotation per joint");
  global.resize(static_cast<std::size_t>(skeleton.size()));
  for (int j = 0; j < skeleton.size(); ++j) {
    const Joint& joint = skeleton.joint(j);
    // A position channel after a rotation translates in the rotated frame: then the channels are
    // applied one by one (local_transform); BVH writers put positions first, so this is rare.
    bool positions_first = true, seen_rotation = false;
    Eigen::Vector3d t = joint.offset;
    for (std::size_t c = 0; c < joint.channels.size(); ++c) {
      const Channel ch = joint.channels[c];
      if (is_rotation(ch)) {
        seen_rotation = true;
      } else if (seen_rotation) {
        positions_first = false;
        break;
      } else {
        t[channel_axis(ch)] += frame[static_cast<std::size_t>(joint.first_channel) + c];
      }
    }
    Eigen::Affine3d local;
    if (positions_first) {
      local.linear() = local_rotations[static_cast<std::size_t>(j)];
      local.translation() = t;
      local.makeAffine();
    } else {
      local = local_transform(skeleton, j, frame);
    }
    const int p = joint.parent;
    global[static_cast<std::size_t>(j)] =
        p < 0 ? local : global[static_cast<std::size_t>(p)] * local;
  }
}

Eigen::MatrixX3d joint_positions(const Skeleton& skeleton, std::span<const double> frame) {
  std::vector<Eigen::Affine3d> global;
  forward_kinematics(skeleton, frame, global);
  Eigen::MatrixX3d p(skeleton.size(), 3);
  for (int j = 0; j < skeleton.size(); ++j) {
    p.row(j) = global[static_cast<std::size_t>(j)].translation().transpose();
  }
  return p;
}

Eigen::MatrixX3d rest_positions(const Skeleton& skeleton) {
  const std::vector<double> zeros(static_cast<std::size_t>(skeleton.channel_count()), 0.0);
  return joint_positions(skeleton, zeros);
}

}  // namespace toonstage::motion
