#pragma once
// Skeleton model of the paper's §3.1: S = (J, B, M), a hierarchy of joints decorated with
// per-frame motion channels, and forward kinematics to global matrices M_i^t and positions p_i^t.
//
// Conventions (shared by the BVH reader/writer, the stretch solver and skinning):
// - Joint 0 is the root; joints are stored parents-first (parent index < child index).
// - A joint's local transform is T(offset) followed by its channels applied in the order they are
//   listed: a position channel translates along its axis, a rotation channel rotates (degrees)
//   about its axis. "Zrotation Xrotation Yrotation" gives R = Rz·Rx·Ry, the BVH convention for
//   any Euler order. Position channels therefore ADD to OFFSET (three.js's BVHLoader reading);
//   the writer puts OFFSET 0 0 0 on every joint whose position is animated so that readers that
//   treat position channels as replacing OFFSET (Blender) agree.
// - End sites are kept as leaf joints flagged `is_end_site` with no channels, so bones to them
//   exist for skinning and the Laplacian.
#include <Eigen/Geometry>

#include <span>
#include <string>
#include <vector>

namespace toonstage::motion {

enum class Channel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

const char* channel_name(Channel c);  // "Xposition", ...
bool is_rotation(Channel c);
int channel_axis(Channel c);  // 0, 1, 2 for X, Y, Z

struct Joint {
  std::string name;
  int parent = -1;  // -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<Channel> channels;
  int first_channel = 0;  // index of channels[0] in a frame's channel vector
  bool is_end_site = false;
  std::vector<int> children;
};

class Skeleton {
 public:
  // Adds a joint (its parent must already exist, or -1 for the first one); returns its index.
  int add_joint(std::string name, int parent, const Eigen::Vector3d& offset,
                std::vector<Channel> channels = {}, bool is_end_site = false);

  const std::vector<Joint>& joints() const { return joints_; }
  const Joint& joint(int i) const { return joints_[static_cast<std::size_t>(i)]; }
  Joint& joint(int i) { return joints_[static_cast<std::size_t>(i)]; }
  int size() const { return static_cast<int>(joints_.size()); }
  int channel_count() const { return channel_count_; }
  // Index of the joint with that name, or -1.
  int find(const std::string& name) const;
  // Bones as (parent, child) pairs, one per non-root joint, in joint order.
  std::vector<std::pair<int, int>> bones() const;
  // Joints that carry motion (not end sites), in order.
  std::vector<int> animated_joints() const;

  // Recomputes first_channel of every joint after channels were edited.
  void renumber_channels();

 private:
  std::vector<Joint> joints_;
  int channel_count_ = 0;
};

// Local transform of joint j for one frame of channel values (size skeleton.channel_count()).
Eigen::Affine3d local_transform(const Skeleton& skeleton, int j, std::span<const double> frame);

// Global transforms M_i (one per joint) for one frame.
void forward_kinematics(const Skeleton& skeleton, std::span<const double> frame,
                        std::vector<Eigen::Affine3d>& global);

// Joint j's local rotation: the product of its rotation channels in order (identity without any).
Eigen::Matrix3d local_rotation(const Skeleton& skeleton, int j, std::span<const double> frame);
// Every joint's local rotation for one frame (resizes `out` to the joint count).
void local_rotations(const Skeleton& skeleton, std::span<const double> frame,
                     std::vector<Eigen::Matrix3d>& out);

// Forward kinematics with each joint's local rotation given (local_rotation() of `frame`, as a
// caller that already has them, e.g. from a rigid fit or a filter's quaternions, passes them):
// the angles are not turned into matrices again, which is most of the cost of an FK pass. The
// position channels still come from `frame`. Same result as forward_kinematics(skeleton, frame)
// up to rounding when local_rotations[j] == local_rotation(skeleton, j, frame).
void forward_kinematics(const Skeleton& skeleton, std::span<const double> frame,
                        std::span<const Eigen::Matrix3d> local_rotations,
                        std::vector<Eigen::Affine3d>& global);

// Global joint positions p_i, #joints by 3.
Eigen::MatrixX3d joint_positions(const Skeleton& skeleton, std::span<const double> frame);

// Rest pose (all channels zero) positions, #joints by 3.
Eigen::MatrixX3d rest_positions(const Skeleton& skeleton);

// A clip: a skeleton plus `frames` rows of channel values (row-major: one frame per row).
struct MotionClip {
  Skeleton skeleton;
  double frame_time = 1.0 / 120.0;  // seconds
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> channels;

  int frame_count() const { return static_cast<int>(channels.rows()); }
  double rate() const { return 1.0 / frame_time; }
  std::span<const double> frame(int t) const {
    return {channels.data() + static_cast<std::ptrdiff_t>(t) * channels.cols(),
            static_cast<std::size_t>(channels.cols())};
  }
};

// Rotation about one axis by `degrees`.
Eigen::Matrix3d axis_rotation(int axis, double degrees);

// The angle a + k·360° (degrees) nearest to `reference`.
double wrap_near(double a, double reference);

// Euler angles (degrees) for rotation matrix R in the order `axes` (R = R_a0·R_a1·R_a2, three
// distinct axes), nearest to `reference` among the equivalent solutions (both Tait–Bryan
// solutions and their 360° shifts), so angle curves stay continuous.
Eigen::Vector3d euler_nearest(const Eigen::Matrix3d& R, const int axes[3],
                              const Eigen::Vector3d& reference);

}  // namespace toonstage::motion
