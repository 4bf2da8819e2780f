#include "core/surface/skinning.hpp"

#include "core/surface/heat_weights.hpp"
#include "core/surface/position_retarget.hpp"

#include "sim/performer/performer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace toonstage;
using surface::SkinningMethod;

namespace {

constexpr double kRadius = 0.2;

// A closed cylinder along +X from 0 to 2 (rings every 0.05), and a two-bone chain along it.
struct Cylinder {
  surface::TriMesh mesh;
  motion::Skeleton skeleton;
  surface::SkinWeights W;
};

Cylinder make_cylinder(double blend_half_width = 0.15) {
  Cylinder c;
  const int rings = 41, seg = 24;
  c.mesh.V.resize(rings * seg, 3);
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < seg; ++s) {
      const double a = 2 * std::numbers::pi * s / seg;
      c.mesh.V.row(r * seg + s) << 0.05 * r, kRadius * std::cos(a), kRadius * std::sin(a);
    }
  }
  c.mesh.F.resize(2 * (rings - 1) * seg, 3);
  int f = 0;
  for (int r = 0; r + 1 < rings; ++r) {
    for (int s = 0; s < seg; ++s) {
      const int a = r * seg + s, b = r * seg + (s + 1) % seg;
      c.mesh.F.row(f++) << a, a + seg, b;
      c.mesh.F.row(f++) << b, a + seg, b + seg;
    }
  }
  using motion::Channel;
  const std::vector<Channel> rot = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  c.skeleton.add_joint("upper", -1, {0, 0, 0},
                       {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                        Channel::kZrotation, Channel::kYrotation, Channel::kXrotation});
  c.skeleton.add_joint("lower", 0, {1, 0, 0}, rot);
  c.skeleton.add_joint("tip", 1, {1, 0, 0}, {}, true);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < c.mesh.vertex_count(); ++i) {
    const double x = c.mesh.V(i, 0);
    const double u = std::clamp((x - (1 - blend_half_width)) / (2 * blend_half_width), 0.0, 1.0);
    if (u < 1) t.emplace_back(i, 0, 1 - u);
    if (u > 0) t.emplace_back(i, 1, u);
  }
  c.W.resize(c.mesh.vertex_count(), 3);
  c.W.setFromTriplets(t.begin(), t.end());
  return c;
}

double axis_distance(const Eigen::MatrixXd& V, int i) {
  return V.row(i).tail<2>().norm();
}

}  // namespace

class SkinningMethods : public ::testing::TestWithParam<SkinningMethod> {};

TEST_P(SkinningMethods, RestPoseReproducesTheBindMesh) {
  const auto c = make_cylinder();
  surface::Skinner skinner(c.skeleton, c.mesh.V, c.W, {GetParam(), true});
  std::vector<double> frame(static_cast<std::size_t>(c.skeleton.channel_count()), 0.0);
  skinner.pose_from_frame(frame);
  Eigen::MatrixXd V;
  skinner.skin(V);
  EXPECT_LT((V - c.mesh.V).cwiseAbs().maxCoeff(), 1e-12);
}

TEST_P(SkinningMethods, RigidRootMotionMovesTheSkinRigidly) {
  const auto c = make_cylinder();
  surface::Skinner skinner(c.skeleton, c.mesh.V, c.W, {GetParam(), true});
  std::vector<double> frame(static_cast<std::size_t>(c.skeleton.channel_count()), 0.0);
  frame[0] = 0.3, frame[1] = -1, frame[2] = 2, frame[3] = 40, frame[4] = -25, frame[5] = 10;
  skinner.pose_from_frame(frame);
  Eigen::MatrixXd V;
  skinner.skin(V);
  std::vector<Eigen::Affine3d> G;
  motion::forward_kinematics(c.skeleton, frame, G);
  for (int i = 0; i < c.mesh.vertex_count(); ++i) {
    const Eigen::Vector3d expect = G[0] * Eigen::Vector3d(c.mesh.V.row(i).transpose());
    ASSERT_LT((V.row(i).transpose() - expect).norm(), 1e-12);
  }
}

// The paper's noted artefact: scaled bone matrices shear the children. Here a stretched parent
// scales only its own bone, the cylinder stays a cylinder, and the child is carried unscaled.
TEST_P(SkinningMethods, StretchedCylinderStaysACylinder) {
  const auto c = make_cylinder();
  for (bool preserve : {true, false}) {
    surface::Skinner skinner(c.skeleton, c.mesh.V, c.W, {GetParam(), preserve});
    std::vector<double> frame(static_cast<std::size_t>(c.skeleton.channel_count()), 0.0);
    frame[4] = 30;  // also rotate the chain: the stretch must follow the bone, not world X
    Eigen::MatrixX3d stretched = motion::joint_positions(c.skeleton, frame);
    const Eigen::Vector3d dir = (stretched.row(1) - stretched.row(0)).normalized();
    stretched.row(1) = stretched.row(0) + 1.5 * dir.transpose();
    stretched.row(2) = stretched.row(1) + dir.transpose();
    skinner.pose_from_stretched(frame, stretched);
    Eigen::MatrixXd V;
    skinner.skin(V);
    // Back into the bone frame to measure.
    const Eigen::Matrix3d R = motion::axis_rotation(1, 30);
    const Eigen::MatrixXd local = (V * R);  // rows: R^T v
    const double across = preserve ? kRadius / std::sqrt(1.5) : kRadius;
    for (int i = 0; i < c.mesh.vertex_count(); ++i) {
      const double x = c.mesh.V(i, 0);
      if (x < 0.8) {
        ASSERT_NEAR(axis_distance(local, i), across, 1e-9) << "vertex " << i;
        ASSERT_NEAR(local(i, 0), 1.5 * x, 1e-9) << "vertex " << i;
      } else if (x > 1.2) {
        ASSERT_NEAR(axis_distance(local, i), kRadius, 1e-9) << "child sheared, vertex " << i;
        ASSERT_NEAR(local(i, 0), x + 0.5, 1e-9) << "vertex " << i;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(LbsAndDqs, SkinningMethods,
                         ::testing::Values(SkinningMethod::kLinear,
                                           SkinningMethod::kDualQuaternion));

TEST(Skinning, DualQuaternionsAvoidTheCandyWrapper) {
  const auto c = make_cylinder(0.3);
  std::vector<double> frame(static_cast<std::size_t>(c.skeleton.channel_count()), 0.0);
  frame[c.skeleton.joint(1).first_channel + 2] = 170;  // twist the lower bone about its axis
  double mid_radius[2];
  for (int m = 0; m < 2; ++m) {
    surface::Skinner skinner(c.skeleton, c.mesh.V, c.W,
                             {m == 0 ? SkinningMethod::kLinear : SkinningMethod::kDualQuaternion});
    skinner.pose_from_frame(frame);
    Eigen::MatrixXd V;
    skinner.skin(V);
    mid_radius[m] = 1e9;
    for (int i = 0; i < c.mesh.vertex_count(); ++i) {
      if (std::abs(c.mesh.V(i, 0) - 1.0) < 1e-9) {
        mid_radius[m] = std::min(mid_radius[m], axis_distance(V, i));
      }
    }
  }
  EXPECT_LT(mid_radius[0], 0.2 * kRadius) << "LBS collapses at the twisted joint";
  EXPECT_GT(mid_radius[1], 0.99 * kRadius) << "DQS keeps the radius";
}

TEST(Skinning, RejectsMismatchedInput) {
  const auto c = make_cylinder();
  EXPECT_THROW(surface::Skinner(c.skeleton, c.mesh.V.topRows(10), c.W), std::invalid_argument);
  surface::SkinWeights bad = c.W;
  bad.coeffRef(0, 0) = 0.5;
  EXPECT_THROW(surface::Skinner(c.skeleton, c.mesh.V, bad), std::invalid_argument);
  surface::Skinner s(c.skeleton, c.mesh.V, c.W);
  std::vector<double> short_frame(3, 0.0);
  EXPECT_THROW(s.pose_from_frame(short_frame), std::invalid_argument);
}

TEST(Skinning, PruneKeepsTheStrongestAndRenormalises) {
  surface::SkinWeights W(2, 5);
  std::vector<Eigen::Triplet<double>> t = {
      {0, 0, 0.1}, {0, 1, 0.4}, {0, 2, 0.3}, {0, 4, 0.2}, {1, 3, 2.0}};
  W.setFromTriplets(t.begin(), t.end());
  const auto P = surface::prune_weights(W, 2);
  EXPECT_EQ(P.row(0).nonZeros(), 2);
  EXPECT_NEAR(P.coeff(0, 1), 0.4 / 0.7, 1e-12);
  EXPECT_NEAR(P.coeff(0, 2), 0.3 / 0.7, 1e-12);
  EXPECT_NEAR(P.coeff(1, 3), 1.0, 1e-12);
}

TEST(Skinning, PerformerFollowsItsMotion) {
  sim::PerformerOptions o;
  o.target_vertices = 1500;
  const auto p = sim::make_performer(o);
  const auto clip = sim::performer_motion(4.0, 30.0);
  surface::Skinner skinner(p.skeleton, p.mesh.V, p.weights);
  Eigen::MatrixXd V;
  const int head = p.skeleton.find("Head");
  const Eigen::MatrixX3d rest = motion::rest_positions(p.skeleton);
  for (int t = 0; t < clip.frame_count(); t += 7) {
    skinner.pose_from_frame(clip.frame(t));
    skinner.skin(V);
    ASSERT_TRUE(V.allFinite());
    const auto P = motion::joint_positions(p.skeleton, clip.frame(t));
    // Head vertices stay rigidly attached around the head joint.
    for (int i = 0; i < p.mesh.vertex_count(); ++i) {
      if (p.weights.coeff(i, head) > 0.999) {
        const double r = (p.mesh.V.row(i) - rest.row(head)).norm();
        ASSERT_NEAR((V.row(i) - P.row(head)).norm(), r, 1e-9);
      }
    }
  }
}

// The live path: joint positions alone (what a marker solve gives), carried over by name from a
// skeleton without end sites, pose the performer close to its true FK pose.
TEST(Skinning, PositionsAlonePoseThePerformerCloseToItsMotion) {
  sim::PerformerOptions o;
  o.target_vertices = 1500;
  const auto p = sim::make_performer(o);
  const auto clip = sim::performer_motion(4.0, 30.0);
  std::vector<std::string> solved_names;  // the joints a marker set solves: no end sites
  std::vector<int> solved_index;
  for (int j = 0; j < p.skeleton.size(); ++j) {
    if (p.skeleton.joint(j).is_end_site) continue;
    solved_names.push_back(p.skeleton.joint(j).name);
    solved_index.push_back(j);
  }
  const surface::PositionRetarget map(p.skeleton, solved_names);
  EXPECT_EQ(map.matched_joints(), static_cast<int>(solved_names.size()));
  EXPECT_THROW(surface::PositionRetarget(p.skeleton, {"NoSuchJoint"}), std::invalid_argument);
  surface::Skinner fk(p.skeleton, p.mesh.V, p.weights), live(p.skeleton, p.mesh.V, p.weights);
  Eigen::MatrixXd Vfk, Vlive;
  Eigen::MatrixX3d solved, mapped;
  std::vector<Eigen::Affine3d> global;
  double worst_mean = 0;
  for (int t = 0; t < clip.frame_count(); t += 5) {
    const auto P = motion::joint_positions(p.skeleton, clip.frame(t));
    solved.resize(static_cast<Eigen::Index>(solved_index.size()), 3);
    for (std::size_t k = 0; k < solved_index.size(); ++k)
      solved.row(static_cast<Eigen::Index>(k)) = P.row(solved_index[k]);
    motion::forward_kinematics(p.skeleton, clip.frame(t), global);
    map.map(solved, global[0].linear(), mapped);
    for (const int j : solved_index) ASSERT_LT((mapped.row(j) - P.row(j)).norm(), 1e-12);
    fk.pose_from_frame(clip.frame(t));
    fk.skin(Vfk);
    live.pose_from_positions(global[0].linear(), mapped);
    live.skin(Vlive);
    ASSERT_TRUE(Vlive.allFinite());
    const double mean = (Vlive - Vfk).rowwise().norm().mean();
    worst_mean = std::max(worst_mean, mean);
  }
  // Without twist about the bone axes the skin differs a little (a few cm at the hands), never
  // by a limb's width on average.
  EXPECT_LT(worst_mean, 0.03);
}

TEST(HeatWeights, FollowTheNearestBoneAndBlendAtTheJoint) {
  const auto c = make_cylinder();
  const auto W = surface::heat_weights(c.mesh, c.skeleton);
  surface::validate_weights(W, c.mesh.vertex_count(), c.skeleton.size(), 1e-9);
  for (int i = 0; i < c.mesh.vertex_count(); ++i) {
    const double x = c.mesh.V(i, 0);
    if (x < 0.5) {
      EXPECT_GT(W.coeff(i, 0), 0.95) << x;
    }
    if (x > 1.5) {
      EXPECT_GT(W.coeff(i, 1), 0.95) << x;
    }
    if (std::abs(x - 1.0) < 1e-9) {
      EXPECT_GT(W.coeff(i, 0), 0.2);
      EXPECT_GT(W.coeff(i, 1), 0.2);
    }
  }
  // And they skin: a bent elbow keeps the upper part rigid.
  surface::Skinner skinner(c.skeleton, c.mesh.V, W);
  std::vector<double> frame(static_cast<std::size_t>(c.skeleton.channel_count()), 0.0);
  frame[c.skeleton.joint(1).first_channel] = 60;
  skinner.pose_from_frame(frame);
  Eigen::MatrixXd V;
  skinner.skin(V);
  for (int i = 0; i < c.mesh.vertex_count(); ++i) {
    if (c.mesh.V(i, 0) < 0.3) {
      ASSERT_LT((V.row(i) - c.mesh.V.row(i)).norm(), 0.01);
    }
  }
}
