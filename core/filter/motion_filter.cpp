#include "core/filter/motion_filter.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace toonstage::filter {

namespace {

constexpr double kPi = std::numbers::pi;

Eigen::Matrix3d rotation_of(std::span<const double> frame, int first, const std::vector<int>& rot,
                            const std::vector<int>& axes) {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (std::size_t k = 0; k < rot.size(); ++k) {
    R = R * motion::axis_rotation(axes[k], frame[static_cast<std::size_t>(first + rot[k])]);
  }
  return R;
}

}  // namespace

StreamingMotionFilter::StreamingMotionFilter(const motion::Skeleton& skeleton, double rate_hz,
                                             CartoonFilterParams params)
    : skeleton_(skeleton),
      filter_(
          [&] {
            // Count the filtered signals first: the channel filter needs its width.
            int n = 0;
            for (const auto& j : skeleton.joints()) n += static_cast<int>(j.channels.size());
            return std::max(1, n);
          }(),
          rate_hz, params) {
  for (const auto& j : skeleton_.joints()) {
    JointMap m;
    m.first_channel = j.first_channel;
    for (std::size_t c = 0; c < j.channels.size(); ++c) {
      if (motion::is_rotation(j.channels[c])) {
        m.rotation.push_back(static_cast<int>(c));
        m.axes.push_back(motion::channel_axis(j.channels[c]));
      } else {
        m.position.push_back(static_cast<int>(c));
      }
    }
    m.rotvec = m.axes.size() == 3 && m.axes[0] != m.axes[1] && m.axes[1] != m.axes[2] &&
               m.axes[0] != m.axes[2];
    m.signal = signals_;
    signals_ += static_cast<int>(m.position.size() + m.rotation.size());
    joints_.push_back(std::move(m));
  }
  prev_.assign(static_cast<std::size_t>(std::max(1, signals_)), 0.0);
  prev_quat_.assign(joints_.size(), Eigen::Vector4d(0, 0, 0, 1));
  sig_in_.assign(static_cast<std::size_t>(std::max(1, signals_)), 0.0);
  sig_out_.assign(sig_in_.size(), 0.0);
}

void StreamingMotionFilter::encode(std::span<const double> in,
                                   std::span<const Eigen::Matrix3d> in_rotations,
                                   std::vector<double>& sig) {
  for (std::size_t ji = 0; ji < joints_.size(); ++ji) {
    const JointMap& m = joints_[ji];
    auto s = static_cast<std::size_t>(m.signal);
    for (int c : m.position) sig[s++] = in[static_cast<std::size_t>(m.first_channel + c)];
    if (m.rotation.empty()) continue;
    if (!m.rotvec) {
      for (int c : m.rotation) {
        double a = in[static_cast<std::size_t>(m.first_channel + c)];
        if (have_prev_) a = motion::wrap_near(a, prev_[s]);
        sig[s] = prev_[s] = a;
        ++s;
      }
      continue;
    }
    const Eigen::Quaterniond q(in_rotations.empty()
                                   ? rotation_of(in, m.first_channel, m.rotation, m.axes)
                                   : in_rotations[ji]);
    Eigen::Vector4d qv = q.coeffs();  // x y z w
    if (have_prev_ && qv.dot(prev_quat_[ji]) < 0.0) qv = -qv;
    prev_quat_[ji] = qv;
    const Eigen::Vector3d u = qv.head<3>();
    const double un = u.norm();
    Eigen::Vector3d prev(prev_[s], prev_[s + 1], prev_[s + 2]);
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    if (un > 1e-12) {
      const double theta = 2.0 * std::atan2(un, qv[3]);  // [0, 2π]
      const Eigen::Vector3d axis = u / un;
      v = theta * axis;
      if (have_prev_) {
        // Of the equivalent vectors (θ + 2πk)·axis, the one nearest the previous frame's: k
        // from the projection of the previous vector on the axis (|k| reaches 2 when the
        // hemisphere-continuous quaternion has crossed w = −1).
        const double k0 = std::round((prev.dot(axis) - theta) / (2.0 * kPi));
        double best = std::numeric_limits<double>::infinity();
        for (double k = k0 - 1.0; k <= k0 + 1.0; k += 1.0) {
          const Eigen::Vector3d c = (theta + 2.0 * kPi * k) * axis;
          const double d = (c - prev).squaredNorm();
          if (d < best) {
            best = d;
            v = c;
          }
        }
      }
    } else if (have_prev_ && qv[3] < 0.0) {
      // A full turn away from identity: keep the previous axis.
      const double pn = prev.norm();
      if (pn > 1e-12) v = prev * (2.0 * kPi / pn);
    }
    for (int a = 0; a < 3; ++a)
      sig[s + static_cast<std::size_t>(a)] = prev_[s + static_cast<std::size_t>(a)] = v[a];
  }
  have_prev_ = true;
}

void StreamingMotionFilter::decode(std::span<const double> sig, std::span<const double> reference,
                                   std::span<double> out,
                                   std::span<Eigen::Matrix3d> out_rotations) const {
  for (std::size_t ji = 0; ji < joints_.size(); ++ji) {
    const JointMap& m = joints_[ji];
    auto s = static_cast<std::size_t>(m.signal);
    for (int c : m.position) out[static_cast<std::size_t>(m.first_channel + c)] = sig[s++];
    if (m.rotation.empty()) {
      if (!out_rotations.empty()) out_rotations[ji].setIdentity();
      continue;
    }
    if (!m.rotvec) {
      for (int c : m.rotation) {
        const auto ch = static_cast<std::size_t>(m.first_channel + c);
        out[ch] = motion::wrap_near(sig[s++], reference[ch]);
      }
      if (!out_rotations.empty())
        out_rotations[ji] = rotation_of(out, m.first_channel, m.rotation, m.axes);
      continue;
    }
    const Eigen::Vector3d v(sig[s], sig[s + 1], sig[s + 2]);
    const double theta = v.norm();
    const Eigen::Matrix3d R = theta > 1e-15 ? Eigen::AngleAxisd(theta, v / theta).toRotationMatrix()
                                            : Eigen::Matrix3d::Identity();
    Eigen::Vector3d ref;
    for (int a = 0; a < 3; ++a) {
      ref[a] = reference[static_cast<std::size_t>(m.first_channel +
                                                  m.rotation[static_cast<std::size_t>(a)])];
    }
    const int axes[3] = {m.axes[0], m.axes[1], m.axes[2]};
    const Eigen::Vector3d e = euler_nearest(R, axes, ref);
    for (int a = 0; a < 3; ++a) {
      out[static_cast<std::size_t>(m.first_channel + m.rotation[static_cast<std::size_t>(a)])] =
          e[a];
    }
    if (!out_rotations.empty()) out_rotations[ji] = R;
  }
}

bool StreamingMotionFilter::emit(bool ok, std::span<double> out,
                                 std::span<Eigen::Matrix3d> out_rotations) {
  if (!ok) return false;
  const std::int64_t t = filter_.output_frame();
  while (raw_first_ < t && !raw_.empty()) {
    raw_.pop_front();
    ++raw_first_;
  }
  if (raw_.empty()) throw std::logic_error("StreamingMotionFilter: lost the reference frame");
  decode(sig_out_, raw_.front(), out, out_rotations);
  raw_.pop_front();
  ++raw_first_;
  return true;
}

void StreamingMotionFilter::check_sizes(std::size_t in, std::size_t out, std::size_t in_rot,
                                        std::size_t out_rot) const {
  const auto n = static_cast<std::size_t>(skeleton_.channel_count());
  if (in != n || out != n)
    throw std::invalid_argument("StreamingMotionFilter: frame size != channel count");
  if ((in_rot != 0 && in_rot != joints_.size()) || (out_rot != 0 && out_rot != joints_.size()))
    throw std::invalid_argument("StreamingMotionFilter: one rotation per joint");
}

bool StreamingMotionFilter::push(std::span<const double> in, std::span<double> out) {
  return push(in, {}, out, {});
}

bool StreamingMotionFilter::push(std::span<const double> in,
                                 std::span<const Eigen::Matrix3d> in_rotations,
                                 std::span<double> out, std::span<Eigen::Matrix3d> out_rotations) {
  check_sizes(in.size(), out.size(), in_rotations.size(), out_rotations.size());
  encode(in, in_rotations, sig_in_);
  raw_.emplace_back(in.begin(), in.end());
  return emit(filter_.push(sig_in_, sig_out_), out, out_rotations);
}

bool StreamingMotionFilter::drain(std::span<double> out) {
  return drain(out, {});
}

bool StreamingMotionFilter::drain(std::span<double> out, std::span<Eigen::Matrix3d> out_rotations) {
  check_sizes(static_cast<std::size_t>(skeleton_.channel_count()), out.size(), 0,
              out_rotations.size());
  return emit(filter_.drain(sig_out_), out, out_rotations);
}

void StreamingMotionFilter::reset() {
  filter_.reset();
  have_prev_ = false;
  raw_.clear();
  raw_first_ = 0;
}

motion::MotionClip filter_motion(const motion::MotionClip& clip,
                                 const CartoonFilterParams& params) {
  motion::MotionClip out;
  out.skeleton = clip.skeleton;
  out.frame_time = clip.frame_time;
  out.channels.resize(clip.channels.rows(), clip.channels.cols());
  if (clip.frame_count() == 0 || clip.skeleton.channel_count() == 0) {
    out.channels = clip.channels;
    return out;
  }
  StreamingMotionFilter f(clip.skeleton, clip.rate(), params);
  const auto n = static_cast<std::size_t>(clip.skeleton.channel_count());
  std::vector<double> frame(n);
  auto store = [&] {
    const auto t = static_cast<Eigen::Index>(f.output_frame());
    for (std::size_t c = 0; c < n; ++c) out.channels(t, static_cast<Eigen::Index>(c)) = frame[c];
  };
  for (int t = 0; t < clip.frame_count(); ++t) {
    if (f.push(clip.frame(t), frame)) store();
  }
  while (f.drain(frame)) store();
  return out;
}

}  // namespace toonstage::filter
