// The stretched BVH the recorder and `toonstage stretch` write, read by an independent reader
// (Assimp's BVH importer, Debian libassimp): its node animation must put every joint where ours
// does. Position channels on every joint with OFFSET 0 is what makes readers that add position
// channels to OFFSET and readers that replace OFFSET with them agree.
#include "core/motion/bvh.hpp"
#include "tests/support/test_data.hpp"

#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <assimp/Importer.hpp>

#include <cmath>
#include <functional>
#include <map>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

// Assimp's global transform of every named node at animation key `k` (keys are per frame).
std::map<std::string, aiMatrix4x4> assimp_globals(const aiScene* scene, unsigned k) {
  std::map<std::string, const aiNodeAnim*> channels;
  const aiAnimation* anim = scene->mAnimations[0];
  for (unsigned c = 0; c < anim->mNumChannels; ++c) {
    channels[anim->mChannels[c]->mNodeName.C_Str()] = anim->mChannels[c];
  }
  std::map<std::string, aiMatrix4x4> out;
  std::function<void(const aiNode*, const aiMatrix4x4&)> walk = [&](const aiNode* n,
                                                                    const aiMatrix4x4& parent) {
    aiMatrix4x4 local = n->mTransformation;
    auto it = channels.find(n->mName.C_Str());
    if (it != channels.end()) {
      const aiNodeAnim* a = it->second;
      const aiVector3D p = a->mPositionKeys[std::min(k, a->mNumPositionKeys - 1)].mValue;
      const aiQuaternion q = a->mRotationKeys[std::min(k, a->mNumRotationKeys - 1)].mValue;
      local = aiMatrix4x4(aiVector3D(1, 1, 1), q, p);
    }
    const aiMatrix4x4 g = parent * local;
    out[n->mName.C_Str()] = g;
    for (unsigned c = 0; c < n->mNumChildren; ++c) walk(n->mChildren[c], g);
  };
  walk(scene->mRootNode, aiMatrix4x4());
  return out;
}

}  // namespace

TEST(BvhAssimp, StretchedSkeletonReadsTheSameInAssimp) {
  auto f = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!f) GTEST_SKIP() << test::skip_reason();
  MotionClip clip = read_bvh(*f);
  clip.channels.conservativeResize(12, Eigen::NoChange);
  const Skeleton stretch = stretchable_skeleton(clip.skeleton);
  MotionClip out;
  out.skeleton = stretch;
  out.frame_time = clip.frame_time;
  out.channels.resize(clip.frame_count(), stretch.channel_count());
  std::vector<Eigen::MatrixX3d> targets;
  for (int t = 0; t < clip.frame_count(); ++t) {
    const Eigen::MatrixX3d p = joint_positions(clip.skeleton, clip.frame(t));
    Eigen::MatrixX3d q = p;
    for (int j = 1; j < clip.skeleton.size(); ++j) {
      const int par = clip.skeleton.joint(j).parent;
      const double s = clip.skeleton.joint(j).is_end_site ? 1.0 : 1.0 + 0.3 * std::sin(j + t);
      q.row(j) = q.row(par) + s * (p.row(j) - p.row(par));
    }
    std::vector<double> frame(static_cast<std::size_t>(stretch.channel_count()));
    stretched_frame(clip.skeleton, clip.frame(t), stretch, q, frame);
    for (std::size_t c = 0; c < frame.size(); ++c) out.channels(t, static_cast<int>(c)) = frame[c];
    targets.push_back(q);
  }
  test::TempDir dir;
  const auto path = dir.path() / "stretched.bvh";
  write_bvh(path, out);

  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path.string(), 0);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  ASSERT_EQ(scene->mNumAnimations, 1u);
  double worst = 0.0;
  int compared = 0;
  for (int t = 0; t < clip.frame_count(); ++t) {
    const auto g = assimp_globals(scene, static_cast<unsigned>(t));
    for (int j : stretch.animated_joints()) {
      auto it = g.find(stretch.joint(j).name);
      ASSERT_NE(it, g.end()) << stretch.joint(j).name;
      const aiMatrix4x4& m = it->second;
      const Eigen::Vector3d a(m.a4, m.b4, m.c4);
      worst = std::max(worst, (a - targets[static_cast<std::size_t>(t)].row(j).transpose()).norm());
      ++compared;
    }
  }
  EXPECT_EQ(compared, 12 * 31);
  // Assimp keeps single precision: ~1e-5 of a ~20-unit figure.
  EXPECT_LT(worst, 1e-4);
}
