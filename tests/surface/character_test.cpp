// Characters from files (core/surface/character_fit.hpp, joint_map.hpp): joint maps, the fit of
// a bare mesh (the MakeHuman base mesh of tests/data) and real third-party rigs from Debian's
// assimp-testmodels package (rigged glTF 2.0, FBX and Collada; scripts/install-deps.sh installs
// it, and these tests fail, not skip, without it).
#include "core/surface/character_fit.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "core/surface/joint_map.hpp"
#include "core/surface/position_retarget.hpp"
#include "core/surface/skinning.hpp"
#include "sim/performer/performer.hpp"
#include "tests/support/test_data.hpp"

using namespace toonstage;
namespace su = toonstage::surface;
namespace fs = std::filesystem;

namespace {

// A file of the assimp-testmodels package ($TOONSTAGE_ASSIMP_MODELS overrides the folder).
fs::path assimp_model(const std::string& relative) {
  const char* env = std::getenv("TOONSTAGE_ASSIMP_MODELS");
  const fs::path dir = env && *env ? fs::path(env) : fs::path("/usr/share/assimp/models");
  return dir / relative;
}
#define REQUIRE_MODEL(path)                                                  \
  if (!fs::exists(path)) {                                                   \
    FAIL() << (path).string()                                                \
           << " is missing: install the Debian package 'assimp-testmodels' " \
              "(scripts/install-deps.sh)";                                   \
  }

std::vector<std::string> names_of(const motion::Skeleton& s) {
  std::vector<std::string> n;
  for (const auto& j : s.joints()) n.push_back(j.name);
  return n;
}

fs::path write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p;
}

// Expects `f` to throw a toonstage::Error whose message contains every one of `parts`.
template <typename F>
void expect_error(F&& f, std::initializer_list<std::string> parts) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    for (const auto& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

// A skeleton with Mixamo's names (two legs, a three-part spine, arms), parents first.
motion::Skeleton mixamo_rig(const std::string& ns = "mixamorig:") {
  motion::Skeleton s;
  using motion::Channel;
  auto add = [&](const std::string& n, const std::string& parent, Eigen::Vector3d off) {
    std::vector<Channel> ch = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
    if (parent.empty())
      ch.insert(ch.begin(), {Channel::kXposition, Channel::kYposition, Channel::kZposition});
    return s.add_joint(ns + n, parent.empty() ? -1 : s.find(ns + parent), off, ch);
  };
  add("Hips", "", {0, 1, 0});
  add("Spine", "Hips", {0, 0.1, 0});
  add("Spine1", "Spine", {0, 0.12, 0});
  add("Spine2", "Spine1", {0, 0.12, 0});
  add("Neck", "Spine2", {0, 0.15, 0});
  add("Head", "Neck", {0, 0.1, 0});
  for (const char* side : {"Left", "Right"}) {
    const double x = std::string(side) == "Left" ? 1 : -1;
    const std::string S = side;
    add(S + "Shoulder", "Spine2", {0.05 * x, 0.1, 0});
    add(S + "Arm", S + "Shoulder", {0.1 * x, 0, 0});
    add(S + "ForeArm", S + "Arm", {0.28 * x, 0, 0});
    add(S + "Hand", S + "ForeArm", {0.25 * x, 0, 0});
    add(S + "UpLeg", "Hips", {0.09 * x, -0.05, 0});
    add(S + "Leg", S + "UpLeg", {0, -0.42, 0});
    add(S + "Foot", S + "Leg", {0, -0.4, 0});
    add(S + "ToeBase", S + "Foot", {0, -0.05, 0.12});
  }
  return s;
}

}  // namespace

TEST(JointMap, ReadsAMappingOfNames) {
  test::TempDir dir;
  const auto f = write_text(dir.path() / "map.yaml", "Hips: pelvis\nLeftUpLeg: thigh_l\n");
  const su::JointMap m = su::read_joint_map(f);
  ASSERT_EQ(m.pairs.size(), 2u);
  EXPECT_EQ(m.pairs[1].first, "LeftUpLeg");
  EXPECT_EQ(m.pairs[1].second, "thigh_l");
  EXPECT_EQ(m.lines[1], 2u);
  EXPECT_TRUE(m.strict);
}

TEST(JointMap, BadFilesNameTheFileAndLine) {
  test::TempDir dir;
  const auto list = write_text(dir.path() / "list.yaml", "- Hips\n- Spine\n");
  expect_error([&] { su::read_joint_map(list); }, {"list.yaml", "mapping"});
  const auto twice = write_text(dir.path() / "twice.yaml", "Hips: pelvis\nSpine: pelvis\n");
  expect_error([&] { su::read_joint_map(twice); }, {"twice.yaml:2", "pelvis", "two pose joints"});
  const auto nested = write_text(dir.path() / "nested.yaml", "Hips: {a: b}\n");
  expect_error([&] { su::read_joint_map(nested); }, {"nested.yaml:1"});
  expect_error([&] { su::read_joint_map(dir.path() / "none.yaml"); }, {"none.yaml"});
}

TEST(JointMap, UnknownNamesInAUserMapAreErrors) {
  test::TempDir dir;
  const auto rig = mixamo_rig();
  const std::vector<std::string> pose = {"Hips", "Spine", "Spine1"};
  const auto bad_pose = write_text(dir.path() / "p.yaml", "Hips: mixamorig:Hips\nPelvis: x\n");
  expect_error([&] { su::bind_joints(su::read_joint_map(bad_pose), pose, rig, "rig.fbx"); },
               {"p.yaml:2", "pose joint 'Pelvis'"});
  const auto bad_rig = write_text(dir.path() / "r.yaml", "Hips: pelvis\n");
  expect_error([&] { su::bind_joints(su::read_joint_map(bad_rig), pose, rig, "rig.fbx"); },
               {"r.yaml:1", "rig joint 'pelvis'", "rig.fbx"});
}

TEST(JointMap, MixamoRigsAreMappedFromTheCmuNames) {
  const auto pose = names_of(sim::performer_skeleton());
  for (const std::string ns : {"mixamorig:", "mixamorig1:", "mixamorig_"}) {
    const auto rig = mixamo_rig(ns);
    const su::JointBinding b = su::bind_joints(su::builtin_joint_map("auto"), pose, rig);
    auto drives = [&](const std::string& cmu) {
      const auto it = std::find(pose.begin(), pose.end(), cmu);
      return b.pose_as_rig_names[static_cast<std::size_t>(it - pose.begin())];
    };
    EXPECT_EQ(drives("Hips"), ns + "Hips");
    EXPECT_EQ(drives("Spine"), ns + "Spine1");   // CMU's mid back
    EXPECT_EQ(drives("Spine1"), ns + "Spine2");  // CMU's chest
    EXPECT_EQ(drives("LeftForeArm"), ns + "LeftForeArm");
    EXPECT_EQ(drives("LHipJoint"), "");
    // Every rig joint but Mixamo's low spine is driven; that one follows the hips.
    EXPECT_EQ(b.mapped, rig.size() - 1) << ns;
    ASSERT_EQ(b.unmapped.size(), 1u);
    EXPECT_EQ(b.unmapped[0], ns + "Spine");
  }
}

TEST(JointMap, AutoMatchesSameNamesAndRefusesAForeignRig) {
  const auto skel = sim::performer_skeleton();
  const su::JointBinding same =
      su::bind_joints(su::builtin_joint_map("auto"), names_of(skel), skel);
  EXPECT_EQ(same.mapped, static_cast<int>(skel.animated_joints().size()));
  motion::Skeleton foreign;
  foreign.add_joint("pelvis", -1, {0, 1, 0});
  foreign.add_joint("spine_01", 0, {0, 0.2, 0});
  expect_error(
      [&] { su::bind_joints(su::builtin_joint_map("auto"), names_of(skel), foreign, "x.glb"); },
      {"drives no joint", "x.glb", "pelvis"});
}

TEST(JointMap, RenamedClipRetargetsThroughTheMap) {
  // A performer clip onto a Mixamo rig: the mapped bones point where the clip's point.
  const auto clip = sim::performer_motion(1.0, 30.0);
  const auto rig = mixamo_rig();
  su::JointBinding b;
  const auto out =
      su::clip_on_character(clip, rig, su::builtin_joint_map("mixamo"), {}, nullptr, &b);
  ASSERT_EQ(out.frame_count(), clip.frame_count());
  for (int t = 0; t < clip.frame_count(); t += 7) {
    const auto ps = motion::joint_positions(clip.skeleton, clip.frame(t));
    const auto pr = motion::joint_positions(rig, out.frame(t));
    const Eigen::Vector3d ds =
        (ps.row(clip.skeleton.find("LeftLeg")) - ps.row(clip.skeleton.find("LeftUpLeg")))
            .normalized();
    const Eigen::Vector3d dr =
        (pr.row(rig.find("mixamorig:LeftLeg")) - pr.row(rig.find("mixamorig:LeftUpLeg")))
            .normalized();
    EXPECT_GT(ds.dot(dr), 0.999) << "frame " << t;
  }
}

// The MakeHuman base mesh (bare, decimetres, A-pose) fitted to the CMU marker set's T-pose.
class MakeHuman : public ::testing::Test {
 protected:
  void SetUp() override {
    file_ = test::shared_data_file("mesh/makehuman_base.obj");
    if (!file_) GTEST_SKIP() << test::skip_reason();
    opts_.group = "body";
  }
  std::optional<fs::path> file_;
  su::CharacterFitOptions opts_;
  motion::Skeleton pose_ = sim::performer_skeleton();
};

TEST_F(MakeHuman, BareMeshIsFittedUprightAndBoundWithHeatWeights) {
  const auto fit = su::fit_character(*file_, pose_, 1.0, opts_);
  const su::Character& c = fit.character;
  EXPECT_FALSE(fit.skin_from_file);
  EXPECT_EQ(fit.up_axis, "y");
  EXPECT_EQ(fit.facing, "+z");  // MakeHuman faces +Z: the feet say so
  EXPECT_EQ(c.mesh.vertex_count(), 13380);
  EXPECT_EQ(names_of(c.skeleton), names_of(pose_));
  EXPECT_NO_THROW(su::validate_weights(c.weights, c.mesh.vertex_count(), c.skeleton.size(), 1e-6));
  // Metres now: about the performer's height, standing on its lowest joint.
  const auto b = su::bounds(c.mesh.V);
  EXPECT_GT(b(1, 1) - b(0, 1), 1.4);
  EXPECT_LT(b(1, 1) - b(0, 1), 2.2);
  // The rig sits inside the skin: every limb joint has mesh within a few centimetres (the
  // T-pose arms were turned down onto the A-pose arms).
  const Eigen::MatrixX3d P = motion::rest_positions(c.skeleton);
  for (const char* j : {"LeftForeArm", "RightForeArm", "LeftHand", "RightHand", "LeftLeg",
                        "RightLeg", "LeftFoot", "RightFoot", "Spine1", "Head"}) {
    const int k = c.skeleton.find(j);
    ASSERT_GE(k, 0) << j;
    const double d = (c.mesh.V.rowwise() - P.row(k)).rowwise().norm().minCoeff();
    EXPECT_LT(d, 0.08) << j << " is " << d << " m from the skin";
  }
  // The hands' vertices follow the hand bones most.
  const int hand = c.skeleton.find("LeftHand"), forearm = c.skeleton.find("LeftForeArm");
  int on_arm = 0, near = 0;
  for (Eigen::Index i = 0; i < c.mesh.V.rows(); ++i) {
    if ((c.mesh.V.row(i) - P.row(hand)).norm() > 0.08) continue;
    ++near;
    double w = 0;
    for (su::SkinWeights::InnerIterator it(c.weights, i); it; ++it)
      if (it.col() == hand || it.col() == forearm ||
          it.col() == c.skeleton.find("LeftFingerBase") || it.col() == c.skeleton.find("LThumb"))
        w += it.value();
    on_arm += w > 0.5 ? 1 : 0;
  }
  ASSERT_GT(near, 10);
  EXPECT_GT(on_arm, 0.9 * near);
}

TEST_F(MakeHuman, FollowsTheStretchedSkeletonByPosition) {
  // The daemon's path: pose joints by name -> PositionRetarget -> Skinner::pose_from_positions.
  const auto fit = su::fit_character(*file_, pose_, 1.0, opts_);
  const su::Character& c = fit.character;
  const su::JointBinding b =
      su::bind_joints(su::builtin_joint_map("auto"), names_of(pose_), c.skeleton);
  su::PositionRetarget map(c.skeleton, b.pose_as_rig_names);
  su::Skinner skinner(c.skeleton, c.mesh.V, c.weights);
  // At the rig's own rest positions the skin does not move.
  Eigen::MatrixX3d mapped;
  map.map(motion::rest_positions(c.skeleton), Eigen::Matrix3d::Identity(), mapped);
  skinner.pose_from_positions(Eigen::Matrix3d::Identity(), mapped);
  Eigen::MatrixXd V;
  skinner.skin(V);
  EXPECT_LT((V - c.mesh.V).cwiseAbs().maxCoeff(), 1e-9);
  // A walking frame of the performer's clip (same joint names): the skinned hands are where the
  // clip's hand joints are.
  const auto clip = sim::performer_motion(2.0, 30.0);
  const int hand = c.skeleton.find("LeftHand");
  const Eigen::MatrixX3d P = motion::rest_positions(c.skeleton);
  std::vector<Eigen::Index> hand_vertices;
  for (Eigen::Index i = 0; i < c.mesh.V.rows(); ++i)
    if ((c.mesh.V.row(i) - P.row(hand)).norm() < 0.08) hand_vertices.push_back(i);
  ASSERT_FALSE(hand_vertices.empty());
  for (int t = 0; t < clip.frame_count(); t += 11) {
    const Eigen::MatrixX3d joints = motion::joint_positions(clip.skeleton, clip.frame(t));
    map.map(joints, Eigen::Matrix3d::Identity(), mapped);
    skinner.pose_from_positions(Eigen::Matrix3d::Identity(), mapped);
    skinner.skin(V);
    ASSERT_TRUE(V.allFinite());
    Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();
    for (auto i : hand_vertices) centre += V.row(i);
    centre /= static_cast<double>(hand_vertices.size());
    EXPECT_LT((centre - joints.row(clip.skeleton.find("LeftHand"))).norm(), 0.1) << "frame " << t;
  }
}

TEST_F(MakeHuman, HeatWeightsAreCachedByTheirInputs) {
  test::TempDir dir;
  opts_.cache_dir = dir.path();
  const auto first = su::fit_character(*file_, pose_, 1.0, opts_);
  EXPECT_FALSE(first.weights_from_cache);
  const auto second = su::fit_character(*file_, pose_, 1.0, opts_);
  EXPECT_TRUE(second.weights_from_cache);
  EXPECT_LT(second.bind_seconds, first.bind_seconds);
  EXPECT_EQ((Eigen::MatrixXd(second.character.weights) - Eigen::MatrixXd(first.character.weights))
                .cwiseAbs()
                .maxCoeff(),
            0.0);
  // Another heat parameter is another binding.
  opts_.heat.heat = 2.0;
  EXPECT_FALSE(su::fit_character(*file_, pose_, 1.0, opts_).weights_from_cache);
  // A damaged cache file is recomputed, not trusted.
  for (const auto& e : fs::directory_iterator(dir.path())) {
    std::ofstream(e.path(), std::ios::binary | std::ios::trunc) << "garbage";
  }
  const auto again = su::fit_character(*file_, pose_, 1.0, opts_);
  EXPECT_FALSE(again.weights_from_cache);
  EXPECT_NO_THROW(su::validate_weights(again.character.weights, again.character.mesh.vertex_count(),
                                       again.character.skeleton.size(), 1e-6));
}

TEST_F(MakeHuman, AZUpCopyIsTurnedUpright) {
  // The same mesh written Z up (Blender's convention), read with up_axis auto.
  test::TempDir dir;
  su::MeshReadOptions ro;
  ro.group = "body";
  su::TriMesh m = su::read_mesh(*file_, ro);
  Eigen::MatrixXd V(m.V.rows(), 3);
  V << m.V.col(0), -m.V.col(2), m.V.col(1);  // Y up, +Z front -> Z up, -Y front
  m.V = V;
  m.N.resize(0, 3);
  su::write_obj(dir.path() / "zup.obj", m);
  su::CharacterFitOptions o;
  const auto fit = su::fit_character(dir.path() / "zup.obj", pose_, 1.0, o);
  EXPECT_EQ(fit.up_axis, "z");
  EXPECT_EQ(fit.facing, "+z");
  const auto ref = su::fit_character(*file_, pose_, 1.0, opts_);
  EXPECT_LT((fit.character.mesh.V - ref.character.mesh.V).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(AssimpModels, GltfSimpleSkinKeepsItsSkinAndFollowsAJointMap) {
  // The glTF tutorial's simple skin: a strip of 10 quads up the Y axis, two joints ("nodes[1]"
  // at the bottom, "nodes[2]" one unit up), weights blending across the middle.
  const fs::path file = assimp_model("glTF2/simple_skin/simple_skin.gltf");
  REQUIRE_MODEL(file);
  motion::Skeleton pose;  // two bones straight up, in metres
  pose.add_joint("Hips", -1, {0, 0, 0});
  pose.add_joint("Spine", 0, {0, 1, 0});
  pose.add_joint("Head", 1, {0, 1, 0}, {}, true);
  su::CharacterFitOptions o;
  o.scale = 1.0;  // the file's units are the pose's: only up and place are fitted
  const auto fit = su::fit_character(file, pose, 1.0, o);
  const su::Character& c = fit.character;
  EXPECT_TRUE(fit.skin_from_file);
  ASSERT_GE(c.skeleton.find("nodes[1]"), 0);
  ASSERT_GE(c.skeleton.find("nodes[2]"), 0);
  EXPECT_NO_THROW(su::validate_weights(c.weights, c.mesh.vertex_count(), c.skeleton.size(), 1e-6));
  // Without a map the names do not meet; with one they do.
  expect_error(
      [&] {
        su::bind_joints(su::builtin_joint_map("auto"), names_of(pose), c.skeleton, file.string());
      },
      {"simple_skin.gltf", "nodes[1]"});
  test::TempDir dir;
  const auto mapfile =
      write_text(dir.path() / "map.yaml", "Hips: \"nodes[1]\"\nSpine: \"nodes[2]\"\n");
  const su::JointBinding b =
      su::bind_joints(su::read_joint_map(mapfile), names_of(pose), c.skeleton);
  EXPECT_EQ(b.mapped, 2);
  // Both of this file's joints sit at one point (0.5, 1, 0): no bone to aim, so it is posed by
  // rotation, the CLI's path (toonstage skin: clip_on_character + FK). The pose's Spine turns
  // 90 degrees about Z: what only the upper joint weighs turns about the joint, what only the
  // lower one weighs stays (up to the root translation retargeting puts the figure at).
  motion::MotionClip clip;
  clip.skeleton = pose;
  using motion::Channel;
  clip.skeleton.joint(0).channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                                     Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  clip.skeleton.joint(1).channels = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  clip.skeleton.renumber_channels();
  clip.channels.setZero(1, clip.skeleton.channel_count());
  clip.channels(0, 6) = 90.0;  // Spine's Z rotation
  const auto on_rig = su::clip_on_character(clip, c.skeleton, su::read_joint_map(mapfile));
  su::Skinner skinner(c.skeleton, c.mesh.V, c.weights, {su::SkinningMethod::kLinear, false});
  skinner.pose_from_frame(on_rig.frame(0));
  Eigen::MatrixXd V;
  skinner.skin(V);
  const Eigen::MatrixX3d P = motion::rest_positions(c.skeleton);
  const int lower = c.skeleton.find("nodes[1]"), upper = c.skeleton.find("nodes[2]");
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d pu = P.row(upper).transpose();
  int top = 0, bottom = 0;
  ASSERT_GT(c.weights.coeff(0, lower), 1 - 1e-9);
  const Eigen::Vector3d shift = (V.row(0) - c.mesh.V.row(0)).transpose();
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Eigen::Vector3d v = c.mesh.V.row(i).transpose(), out = V.row(i).transpose() - shift;
    if (c.weights.coeff(i, lower) > 1 - 1e-9) {
      ++bottom;
      EXPECT_LT((out - v).norm(), 1e-6) << "vertex " << i;
    }
    if (c.weights.coeff(i, upper) > 1 - 1e-9) {
      ++top;
      EXPECT_LT((out - (pu + R * (v - pu))).norm(), 1e-6) << "vertex " << i;
    }
  }
  EXPECT_GT(top, 0);
  EXPECT_GT(bottom, 0);
}

TEST(AssimpModels, FbxRigsKeepTheirWeightsAndBindPose) {
  const motion::Skeleton pose = sim::performer_skeleton();
  for (const char* name : {"FBX/huesitos.fbx", "FBX/animation_with_skeleton.fbx"}) {
    const fs::path file = assimp_model(name);
    REQUIRE_MODEL(file);
    const su::Character raw = su::read_character(file);
    ASSERT_TRUE(raw.has_skin()) << name;
    const auto fit = su::fit_character(file, pose, 1.0);
    const su::Character& c = fit.character;
    EXPECT_TRUE(fit.skin_from_file) << name;
    EXPECT_GT(c.skeleton.size(), 3) << name;
    EXPECT_NO_THROW(
        su::validate_weights(c.weights, c.mesh.vertex_count(), c.skeleton.size(), 1e-6));
    // The file's weights as they were (the fit moves the mesh, not the binding).
    EXPECT_EQ((Eigen::MatrixXd(c.weights) - Eigen::MatrixXd(raw.weights)).cwiseAbs().maxCoeff(),
              0.0)
        << name;
    int used = 0;
    for (int j = 0; j < c.weights.cols(); ++j) used += c.weights.col(j).sum() > 0 ? 1 : 0;
    EXPECT_GT(used, 2) << name;
    // Bind pose kept: mesh and rig moved by the one similarity of the fit, so the rig's rest
    // pose is still the mesh's bind pose.
    auto moved = [&](const Eigen::MatrixXd& X) {
      Eigen::MatrixXd Y = (fit.scale * fit.rotation * X.transpose()).transpose();
      Y.rowwise() += fit.translation.transpose();
      return Y;
    };
    EXPECT_LT((moved(raw.mesh.V) - c.mesh.V).cwiseAbs().maxCoeff(), 1e-9) << name;
    EXPECT_LT((moved(motion::rest_positions(raw.skeleton)) - motion::rest_positions(c.skeleton))
                  .cwiseAbs()
                  .maxCoeff(),
              1e-9)
        << name;
    const auto b = su::bounds(c.mesh.V);
    EXPECT_GT(b(1, 1) - b(0, 1), 1.0) << name;  // scaled to the pose skeleton's height
  }
}

TEST(AssimpModels, ColladaFilesLoad) {
  const motion::Skeleton pose = sim::performer_skeleton();
  // A Collada skin (one bone: a rigid attachment, so bound as a bare mesh would be).
  const fs::path skinned = assimp_model("Collada/box_nested_animation.dae");
  REQUIRE_MODEL(skinned);
  const su::Character raw = su::read_character(skinned);
  EXPECT_GE(raw.skeleton.size(), 1);
  EXPECT_GT(raw.mesh.face_count(), 0);
  // A bare Collada human (zipped .zae): fitted and bound with heat weights.
  const fs::path human = assimp_model("Collada/human.zae");
  REQUIRE_MODEL(human);
  const auto fit = su::fit_character(human, pose, 1.0);
  EXPECT_FALSE(fit.skin_from_file);
  EXPECT_NO_THROW(su::validate_weights(fit.character.weights, fit.character.mesh.vertex_count(),
                                       fit.character.skeleton.size(), 1e-6));
}

TEST(AssimpModels, ASkinThatReferencesAMissingBoneNamesTheFileAndTheBone) {
  // anim_test.x's mesh is weighted to "joint3", which no frame of the file defines.
  const fs::path file = assimp_model("X/anim_test.x");
  REQUIRE_MODEL(file);
  expect_error([&] { su::read_character(file); }, {"anim_test.x", "'joint3'", "hierarchy"});
  expect_error([&] { su::fit_character(file, sim::performer_skeleton(), 1.0); },
               {"anim_test.x", "joint3"});
}

TEST(AssimpModels, BrokenFilesAreErrorsNamingTheFile) {
  for (const char* name : {"glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf",
                           "glTF2/MissingBin/BoxTextured.gltf", "glTF2/wrongTypes/badArray.gltf"}) {
    const fs::path file = assimp_model(name);
    REQUIRE_MODEL(file);
    try {
      su::fit_character(file, sim::performer_skeleton(), 1.0);
      ADD_FAILURE() << name << " loaded";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(file.filename().string()), std::string::npos)
          << e.what();
    }
  }
}

TEST(CharacterFit, AMeshWithoutTrianglesIsAnErrorNamingTheFile) {
  test::TempDir dir;
  const auto points = write_text(dir.path() / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  expect_error([&] { su::fit_character(points, sim::performer_skeleton(), 1.0); },
               {"points.obj", "no faces"});
  const auto ply = write_text(dir.path() / "empty.ply",
                              "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty "
                              "float y\nproperty float z\nelement face 0\nproperty list uchar int "
                              "vertex_indices\nend_header\n");
  expect_error([&] { su::fit_character(ply, sim::performer_skeleton(), 1.0); }, {"empty.ply"});
  expect_error(
      [&] { su::fit_character(dir.path() / "missing.glb", sim::performer_skeleton(), 1.0); },
      {"missing.glb"});
}
