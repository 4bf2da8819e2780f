# Marker set for the CMU cgspeed 31-joint skeleton (shared/data/bvh/cmu_*.bvh and the simulated
# performer): a virtual set for the simulated stage, where the hub emulator generates markers from
# a skeleton clip with it and the pipeline solves them back.
#
# Offsets are metres in each joint's local frame. The CMU skeleton's joint frames are world-aligned
# in its T-pose (Y up, +Z front, +X the performer's left), so an offset reads as a direction on the
# standing body. Each joint is solved from markers placed symmetrically around it (their centroid
# is the joint centre); pelvis, chest and head carry 4-marker clusters for rigid fits, which the
# joints at the same place (LHipJoint, LowerBack, Neck, shoulders) share. A real stage would list
# its own labels and offsets here: the format is documented in core/motion/marker_set.hpp.
name: cmu-31
units: m
max_gap_frames: 30
markers:
  - {label: LFWT, joint: Hips, offset: [0.12, 0.0, 0.1]}
  - {label: RFWT, joint: Hips, offset: [-0.12, 0.0, 0.1]}
  - {label: LBWT, joint: Hips, offset: [0.12, 0.0, -0.1]}
  - {label: RBWT, joint: Hips, offset: [-0.12, 0.0, -0.1]}
  - {label: LFCH, joint: Spine1, offset: [0.11, 0.0, 0.11]}
  - {label: RFCH, joint: Spine1, offset: [-0.11, 0.0, 0.11]}
  - {label: LBCH, joint: Spine1, offset: [0.11, 0.0, -0.11]}
  - {label: RBCH, joint: Spine1, offset: [-0.11, 0.0, -0.11]}
  - {label: LFHD, joint: Head, offset: [0.08, 0.05, 0.09]}
  - {label: RFHD, joint: Head, offset: [-0.08, 0.05, 0.09]}
  - {label: LBHD, joint: Head, offset: [0.08, 0.05, -0.09]}
  - {label: RBHD, joint: Head, offset: [-0.08, 0.05, -0.09]}
  - {label: STRN, joint: Spine, offset: [0.0, 0.0, 0.1]}
  - {label: T10, joint: Spine, offset: [0.0, 0.0, -0.1]}
  - {label: FNCK, joint: Neck1, offset: [0.0, 0.0, 0.06]}
  - {label: C7, joint: Neck1, offset: [0.0, 0.0, -0.06]}
  - {label: LHPL, joint: LeftUpLeg, offset: [0.08, 0.0, 0.0]}
  - {label: LHPM, joint: LeftUpLeg, offset: [-0.08, 0.0, 0.0]}
  - {label: LKNE, joint: LeftLeg, offset: [0.06, 0.0, 0.0]}
  - {label: LKNM, joint: LeftLeg, offset: [-0.06, 0.0, 0.0]}
  - {label: LANK, joint: LeftFoot, offset: [0.045, 0.0, 0.0]}
  - {label: LANM, joint: LeftFoot, offset: [-0.045, 0.0, 0.0]}
  - {label: LTOE, joint: LeftToeBase, offset: [0.04, 0.0, 0.0]}
  - {label: LTOM, joint: LeftToeBase, offset: [-0.04, 0.0, 0.0]}
  - {label: LSHF, joint: LeftArm, offset: [0.0, 0.0, 0.06]}
  - {label: LSHB, joint: LeftArm, offset: [0.0, 0.0, -0.06]}
  - {label: LELF, joint: LeftForeArm, offset: [0.0, 0.0, 0.045]}
  - {label: LELB, joint: LeftForeArm, offset: [0.0, 0.0, -0.045]}
  - {label: LWRF, joint: LeftHand, offset: [0.0, 0.0, 0.03]}
  - {label: LWRB, joint: LeftHand, offset: [0.0, 0.0, -0.03]}
  - {label: LFIF, joint: LeftHandIndex1, offset: [0.0, 0.0, 0.015]}
  - {label: LFIB, joint: LeftHandIndex1, offset: [0.0, 0.0, -0.015]}
  - {label: RHPL, joint: RightUpLeg, offset: [-0.08, 0.0, 0.0]}
  - {label: RHPM, joint: RightUpLeg, offset: [0.08, 0.0, 0.0]}
  - {label: RKNE, joint: RightLeg, offset: [-0.06, 0.0, 0.0]}
  - {label: RKNM, joint: RightLeg, offset: [0.06, 0.0, 0.0]}
  - {label: RANK, joint: RightFoot, offset: [-0.045, 0.0, 0.0]}
  - {label: RANM, joint: RightFoot, offset: [0.045, 0.0, 0.0]}
  - {label: RTOE, joint: RightToeBase, offset: [-0.04, 0.0, 0.0]}
  - {label: RTOM, joint: RightToeBase, offset: [0.04, 0.0, 0.0]}
  - {label: RSHF, joint: RightArm, offset: [0.0, 0.0, 0.06]}
  - {label: RSHB, joint: RightArm, offset: [0.0, 0.0, -0.06]}
  - {label: RELF, joint: RightForeArm, offset: [0.0, 0.0, 0.045]}
  - {label: RELB, joint: RightForeArm, offset: [0.0, 0.0, -0.045]}
  - {label: RWRF, joint: RightHand, offset: [0.0, 0.0, 0.03]}
  - {label: RWRB, joint: RightHand, offset: [0.0, 0.0, -0.03]}
  - {label: RFIF, joint: RightHandIndex1, offset: [0.0, 0.0, 0.015]}
  - {label: RFIB, joint: RightHandIndex1, offset: [0.0, 0.0, -0.015]}
joints:
  - {joint: Hips, markers: [LFWT, RFWT, LBWT, RBWT], fit: rigid}
  - {joint: LHipJoint, markers: [LFWT, RFWT, LBWT, RBWT], fit: rigid}
  - {joint: RHipJoint, markers: [LFWT, RFWT, LBWT, RBWT], fit: rigid}
  - {joint: LowerBack, markers: [LFWT, RFWT, LBWT, RBWT], fit: rigid}
  - {joint: Spine1, markers: [LFCH, RFCH, LBCH, RBCH], fit: rigid}
  - {joint: Neck, markers: [LFCH, RFCH, LBCH, RBCH], fit: rigid}
  - {joint: LeftShoulder, markers: [LFCH, RFCH, LBCH, RBCH], fit: rigid}
  - {joint: RightShoulder, markers: [LFCH, RFCH, LBCH, RBCH], fit: rigid}
  - {joint: Head, markers: [LFHD, RFHD, LBHD, RBHD], fit: rigid}
  - {joint: Spine, markers: [STRN, T10]}
  - {joint: Neck1, markers: [FNCK, C7]}
  - {joint: LeftUpLeg, markers: [LHPL, LHPM]}
  - {joint: LeftLeg, markers: [LKNE, LKNM]}
  - {joint: LeftFoot, markers: [LANK, LANM]}
  - {joint: LeftToeBase, markers: [LTOE, LTOM]}
  - {joint: LeftArm, markers: [LSHF, LSHB]}
  - {joint: LeftForeArm, markers: [LELF, LELB]}
  - {joint: LeftHand, markers: [LWRF, LWRB]}
  - {joint: LeftFingerBase, markers: [LWRF, LWRB]}
  - {joint: LThumb, markers: [LWRF, LWRB]}
  - {joint: LeftHandIndex1, markers: [LFIF, LFIB]}
  - {joint: RightUpLeg, markers: [RHPL, RHPM]}
  - {joint: RightLeg, markers: [RKNE, RKNM]}
  - {joint: RightFoot, markers: [RANK, RANM]}
  - {joint: RightToeBase, markers: [RTOE, RTOM]}
  - {joint: RightArm, markers: [RSHF, RSHB]}
  - {joint: RightForeArm, markers: [RELF, RELB]}
  - {joint: RightHand, markers: [RWRF, RWRB]}
  - {joint: RightFingerBase, markers: [RWRF, RWRB]}
  - {joint: RThumb, markers: [RWRF, RWRB]}
  - {joint: RightHandIndex1, markers: [RFIF, RFIB]}
hierarchy:                     # the CMU cgspeed joints, parents first (for marker-only input);
# offsets: the cgspeed T-pose (02_04.bvh) in metres, the rest pose of the rotation solve
  - {joint: Hips, parent: ~, offset: [0, 0, 0]}
  - {joint: LHipJoint, parent: Hips, offset: [0, 0, 0]}
  - {joint: LeftUpLeg, parent: LHipJoint, offset: [0.0935, -0.1018, 0.0353]}
  - {joint: LeftLeg, parent: LeftUpLeg, offset: [0.1466, -0.4028, 0]}
  - {joint: LeftFoot, parent: LeftLeg, offset: [0.1407, -0.3865, 0]}
  - {joint: LeftToeBase, parent: LeftFoot, offset: [0.0111, -0.0306, 0.1211]}
  - {joint: RHipJoint, parent: Hips, offset: [0, 0, 0]}
  - {joint: RightUpLeg, parent: RHipJoint, offset: [-0.0909, -0.1018, 0.0353]}
  - {joint: RightLeg, parent: RightUpLeg, offset: [-0.1465, -0.4024, 0]}
  - {joint: RightFoot, parent: RightLeg, offset: [-0.1393, -0.3827, 0]}
  - {joint: RightToeBase, parent: RightFoot, offset: [-0.013, -0.0357, 0.1204]}
  - {joint: LowerBack, parent: Hips, offset: [0, 0, 0]}
  - {joint: Spine, parent: LowerBack, offset: [0.0011, 0.116, -0.008]}
  - {joint: Spine1, parent: Spine, offset: [0.0006, 0.1165, -0.0033]}
  - {joint: Neck, parent: Spine1, offset: [0, 0, 0]}
  - {joint: Neck1, parent: Neck, offset: [0.0004, 0.0885, 0.0084]}
  - {joint: Head, parent: Neck1, offset: [0.0019, 0.0881, -0.0056]}
  - {joint: LeftShoulder, parent: Spine1, offset: [0, 0, 0]}
  - {joint: LeftArm, parent: LeftShoulder, offset: [0.1999, 0.051, -0.0098]}
  - {joint: LeftForeArm, parent: LeftArm, offset: [0.2746, 0, 0]}
  - {joint: LeftHand, parent: LeftForeArm, offset: [0.1894, 0, 0]}
  - {joint: LeftFingerBase, parent: LeftHand, offset: [0, 0, 0]}
  - {joint: LeftHandIndex1, parent: LeftFingerBase, offset: [0.0373, 0, 0]}
  - {joint: LThumb, parent: LeftHand, offset: [0, 0, 0]}
  - {joint: RightShoulder, parent: Spine1, offset: [0, 0, 0]}
  - {joint: RightArm, parent: RightShoulder, offset: [-0.1974, 0.0429, -0.0184]}
  - {joint: RightForeArm, parent: RightArm, offset: [-0.2837, 0, 0]}
  - {joint: RightHand, parent: RightForeArm, offset: [-0.1899, 0, 0]}
  - {joint: RightFingerBase, parent: RightHand, offset: [0, 0, 0]}
  - {joint: RightHandIndex1, parent: RightFingerBase, offset: [-0.0412, 0, 0]}
  - {joint: RThumb, parent: RightHand, offset: [0, 0, 0]}
