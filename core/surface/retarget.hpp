#pragma once
// Retargeting a clip onto another skeleton by joint name (e.g. a CMU BVH onto the performer or
// a rigged character): each target joint takes the source joint's global rotation, corrected so
// the target bone points where the source bone points (the two rest poses may differ: CMU
// cgspeed files rest with the legs spread 20 degrees, the performer stands straight). Joints
// without a namesake keep their parent's orientation. The target keeps its own offsets; the root
// translation is scaled by the ratio of rest hip heights above the lowest joint.
#include "core/motion/skeleton.hpp"

namespace toonstage::surface {

struct RetargetOptions {
  double translation_scale = 0.0;  // source units -> target units; 0 = from the rest poses
};

struct RetargetReport {
  int matched_joints = 0;  // target joints that found a namesake in the source
  double translation_scale = 1.0;
};

// The clip re-expressed on `target` (which must have 3 rotation channels of distinct axes on
// every animated joint, and position channels before the rotations on the root). Throws
// std::invalid_argument when no joint name matches.
motion::MotionClip retarget(const motion::MotionClip& source, const motion::Skeleton& target,
                            const RetargetOptions& options = {}, RetargetReport* report = nullptr);

}  // namespace toonstage::surface
