#pragma once
// The cartoon pose to VMC-protocol receivers (VSeeFace, EVMC4U in Unity, Blender add-ons): OSC
// over UDP (liblo), one bundle per emitted frame:
//   /VMC/Ext/Root/Pos  s f f f f f f f   "root", position, rotation x y z w (the Hips)
//   /VMC/Ext/Bone/Pos  s f f f f f f f   Unity humanoid bone name, local position, local rotation
//   /VMC/Ext/OK        i                 1 (a pose is available)
//   /VMC/Ext/T         f                 seconds since the sender opened
// Unity's frame is left-handed (Y up, Z forward, X right): positions mirror x, quaternions
// (x, y, z, w) become (x, −y, −z, w). Bones are the skeleton's joints that have a Unity
// humanoid namesake (built-in maps for the CMU/BVH names and Mixamo's `mixamorig:*`); a joint
// without one passes its rotation on to its mapped children, so every mapped bone's rotation is
// relative to its nearest mapped ancestor. Rotations are relative to the skeleton's rest pose
// (the CMU cgspeed T-pose for the marker sets and CMU clips), as receivers expect of a T-pose
// avatar.
#include <Eigen/Core>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/common/error.hpp"

namespace toonstage::host {

// The Unity humanoid bone (HumanBodyBones name) of a skeleton joint name, or "" when none.
std::string unity_humanoid_bone(const std::string& joint);

struct VmcPose {
  const Eigen::MatrixX3d* positions = nullptr;  // #J x 3 global, metres, right-handed Y up
  const Eigen::MatrixX4d* rotations = nullptr;  // #J x 4 global (w x y z)
};

class VmcSender {
 public:
  VmcSender();
  ~VmcSender();
  // Opens the UDP destination and maps the joints (names and parents: index into the same
  // list, −1 for the root) to Unity bones. kInvalidArgument when no joint maps to Hips.
  Status open(const std::string& host, int port, const std::vector<std::string>& joint_names,
              const std::vector<int>& parents);
  bool is_open() const { return open_.load(std::memory_order_acquire); }
  int mapped_bones() const;
  bool send(const VmcPose& pose);
  std::uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }
  std::uint64_t errors() const { return errors_.load(std::memory_order_relaxed); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> open_{false};
  std::atomic<std::uint64_t> sent_{0}, errors_{0};
};

}  // namespace toonstage::host
