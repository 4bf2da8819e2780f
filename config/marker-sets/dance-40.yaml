# Marker set for c3d.org's Dance.c3d (tests/data/c3d-org, sample 13): 40 unlabelled markers
# (Channel101..Channel164), X up, in mm. The labels were assigned by where each marker sits on the
# body in the take's first frame (4-marker clusters on the head, the chest's midline and the
# pelvis; 3 markers round each shoulder and above each knee; a 4-marker cluster on each forearm
# and on each foot, the foremost a toe marker), for a 15-joint figure without elbows or hip
# joints: a coarse solve, enough for the gallery's Fig. 2/3 picture (scripts/gallery.sh), not an
# anatomical model. Rigid-cluster offsets are the first frame's, in a joint frame with Y up, +Z to
# the front and +X to the performer's left (the data's -Y). No hierarchy offsets: the rest pose
# and the bone lengths are calibrated from the take.
name: dance-40
units: mm
max_gap_frames: 30
markers:
  - {label: Channel113, joint: Hips, offset: [-131.8, -6.4, 85.3]}
  - {label: Channel114, joint: Hips, offset: [-78.6, -6.8, -96.0]}
  - {label: Channel159, joint: Hips, offset: [99.7, 13.2, -105.0]}
  - {label: Channel160, joint: Hips, offset: [110.7, 0.0, 115.7]}
  - {label: Channel109, joint: Spine1, offset: [-30.4, -98.4, 120.5]}
  - {label: Channel110, joint: Spine1, offset: [7.6, 20.5, 125.3]}
  - {label: Channel163, joint: Spine1, offset: [6.4, -27.3, -142.5]}
  - {label: Channel164, joint: Spine1, offset: [16.4, 105.3, -103.3]}
  - {label: Channel101, joint: Head, offset: [51.0, 7.1, -68.7]}
  - {label: Channel102, joint: Head, offset: [91.5, 7.1, -10.2]}
  - {label: Channel103, joint: Head, offset: [-68.5, -9.8, 76.1]}
  - {label: Channel104, joint: Head, offset: [-74.0, -4.3, 2.9]}
  - {label: Channel117, joint: RightArm, offset: [0, 0, 0]}
  - {label: Channel118, joint: RightArm, offset: [0, 0, 0]}
  - {label: Channel119, joint: RightArm, offset: [0, 0, 0]}
  - {label: Channel125, joint: RightHand, offset: [0, 0, 0]}
  - {label: Channel126, joint: RightHand, offset: [0, 0, 0]}
  - {label: Channel127, joint: RightHand, offset: [0, 0, 0]}
  - {label: Channel128, joint: RightHand, offset: [0, 0, 0]}
  - {label: Channel154, joint: LeftArm, offset: [0, 0, 0]}
  - {label: Channel155, joint: LeftArm, offset: [0, 0, 0]}
  - {label: Channel156, joint: LeftArm, offset: [0, 0, 0]}
  - {label: Channel145, joint: LeftHand, offset: [0, 0, 0]}
  - {label: Channel146, joint: LeftHand, offset: [0, 0, 0]}
  - {label: Channel147, joint: LeftHand, offset: [0, 0, 0]}
  - {label: Channel148, joint: LeftHand, offset: [0, 0, 0]}
  - {label: Channel121, joint: RightLeg, offset: [0, 0, 0]}
  - {label: Channel122, joint: RightLeg, offset: [0, 0, 0]}
  - {label: Channel123, joint: RightLeg, offset: [0, 0, 0]}
  - {label: Channel130, joint: RightFoot, offset: [0, 0, 0]}
  - {label: Channel131, joint: RightFoot, offset: [0, 0, 0]}
  - {label: Channel132, joint: RightFoot, offset: [0, 0, 0]}
  - {label: Channel129, joint: RightToeBase, offset: [0, 0, 0]}
  - {label: Channel150, joint: LeftLeg, offset: [0, 0, 0]}
  - {label: Channel151, joint: LeftLeg, offset: [0, 0, 0]}
  - {label: Channel152, joint: LeftLeg, offset: [0, 0, 0]}
  - {label: Channel142, joint: LeftFoot, offset: [0, 0, 0]}
  - {label: Channel143, joint: LeftFoot, offset: [0, 0, 0]}
  - {label: Channel144, joint: LeftFoot, offset: [0, 0, 0]}
  - {label: Channel141, joint: LeftToeBase, offset: [0, 0, 0]}
joints:
  - {joint: Hips, markers: [Channel113, Channel114, Channel159, Channel160], fit: rigid}
  - {joint: Spine1, markers: [Channel109, Channel110, Channel163, Channel164], fit: rigid}
  - {joint: Head, markers: [Channel101, Channel102, Channel103, Channel104], fit: rigid}
  - {joint: RightArm, markers: [Channel117, Channel118, Channel119]}
  - {joint: RightHand, markers: [Channel125, Channel126, Channel127, Channel128]}
  - {joint: LeftArm, markers: [Channel154, Channel155, Channel156]}
  - {joint: LeftHand, markers: [Channel145, Channel146, Channel147, Channel148]}
  - {joint: RightLeg, markers: [Channel121, Channel122, Channel123]}
  - {joint: RightFoot, markers: [Channel130, Channel131, Channel132]}
  - {joint: RightToeBase, markers: [Channel129]}
  - {joint: LeftLeg, markers: [Channel150, Channel151, Channel152]}
  - {joint: LeftFoot, markers: [Channel142, Channel143, Channel144]}
  - {joint: LeftToeBase, markers: [Channel141]}
hierarchy:
  - {joint: Hips, parent: ~}
  - {joint: Spine1, parent: Hips}
  - {joint: Head, parent: Spine1}
  - {joint: RightArm, parent: Spine1}
  - {joint: RightHand, parent: RightArm}
  - {joint: LeftArm, parent: Spine1}
  - {joint: LeftHand, parent: LeftArm}
  - {joint: RightLeg, parent: Hips}
  - {joint: RightFoot, parent: RightLeg}
  - {joint: RightToeBase, parent: RightFoot}
  - {joint: LeftLeg, parent: Hips}
  - {joint: LeftFoot, parent: LeftLeg}
  - {joint: LeftToeBase, parent: LeftFoot}
