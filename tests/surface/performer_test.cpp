#include "sim/performer/performer.hpp"

#include "core/surface/skinning.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
#include <set>

using namespace toonstage;

namespace {

const sim::Performer& small_performer() {
  static const sim::Performer p = [] {
    sim::PerformerOptions o;
    o.target_vertices = 3000;
    return sim::make_performer(o);
  }();
  return p;
}

// Signed volume of a closed mesh (positive when faces wind counter-clockwise seen from outside).
double signed_volume(const surface::TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.face_count(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

}  // namespace

TEST(Performer, MeshIsAClosedOrientedGenusZeroManifold) {
  const auto& p = small_performer();
  const auto& m = p.mesh;
  ASSERT_GT(m.vertex_count(), 0);
  // Every directed edge exactly once and its twin exactly once: closed, manifold, oriented.
  std::map<std::pair<int, int>, int> directed;
  for (int f = 0; f < m.face_count(); ++f) {
    for (int k = 0; k < 3; ++k) ++directed[{m.F(f, k), m.F(f, (k + 1) % 3)}];
  }
  for (const auto& [e, n] : directed) {
    ASSERT_EQ(n, 1) << "edge " << e.first << "-" << e.second << " used " << n << " times";
    ASSERT_EQ(directed.count({e.second, e.first}), 1u) << "boundary edge";
  }
  const long E = static_cast<long>(directed.size()) / 2;
  EXPECT_EQ(m.vertex_count() - E + m.face_count(), 2) << "Euler characteristic";
  EXPECT_GT(signed_volume(m), 0.03);  // outward normals, a human-sized volume (m^3)
  EXPECT_LT(signed_volume(m), 0.2);
  // Every vertex is used.
  std::set<int> used(m.F.data(), m.F.data() + m.F.size());
  EXPECT_EQ(static_cast<int>(used.size()), m.vertex_count());
}

TEST(Performer, MeetsTheVertexBudgetAndStandsOnTheFloor) {
  const auto& p = small_performer();
  EXPECT_GT(p.mesh.vertex_count(), 3000 * 0.8);
  EXPECT_LT(p.mesh.vertex_count(), 3000 * 1.2);
  const auto b = surface::bounds(p.mesh.V);
  EXPECT_NEAR(b(0, 1), 0.0, 0.03);  // soles on y = 0
  EXPECT_GT(b(1, 1), 1.6);          // head top
  EXPECT_LT(b(1, 1), 1.85);
  EXPECT_GT(b(1, 0) - b(0, 0), 1.5);     // T-pose arm span
  EXPECT_NEAR(b(1, 0), -b(0, 0), 0.02);  // left-right symmetric
  ASSERT_EQ(p.mesh.UV.rows(), p.mesh.vertex_count());
  EXPECT_GE(p.mesh.UV.minCoeff(), 0.0);
  EXPECT_LE(p.mesh.UV.maxCoeff(), 1.0);
  ASSERT_EQ(p.mesh.N.rows(), p.mesh.vertex_count());
}

TEST(Performer, ColoursAreThePatternFunctionAndNameTheParts) {
  const auto& p = small_performer();
  ASSERT_EQ(p.mesh.C.rows(), p.mesh.vertex_count());
  std::map<sim::BodyPart, int> base_hits, counts;
  for (int i = 0; i < p.mesh.vertex_count(); ++i) {
    const Eigen::Vector3d v = p.mesh.V.row(i);
    const Eigen::Vector3f c = sim::pattern_colour(v);
    ASSERT_LT((p.mesh.C.row(i).transpose() - c).norm(), 1e-6);
    const auto part = p.vertex_part[static_cast<std::size_t>(i)];
    EXPECT_EQ(part, sim::body_part_at(v));
    ++counts[part];
    if ((c - sim::part_base_colour(part)).norm() < 1e-6) ++base_hits[part];
  }
  EXPECT_EQ(static_cast<int>(counts.size()), sim::kBodyPartCount) << "every part has vertices";
  // Base colours are pairwise distinct (left differs from right).
  for (int a = 0; a < sim::kBodyPartCount; ++a) {
    for (int b = a + 1; b < sim::kBodyPartCount; ++b) {
      EXPECT_GT((sim::part_base_colour(sim::BodyPart(a)) - sim::part_base_colour(sim::BodyPart(b)))
                    .norm(),
                0.15);
    }
  }
  for (const auto& [part, n] : counts) {
    EXPECT_GT(base_hits[part], n / 3) << sim::body_part_name(part);
  }
  // Sidedness: the left hand is at +X.
  EXPECT_EQ(sim::body_part_at({0.8, 1.33, 0}), sim::BodyPart::kLeftHand);
  EXPECT_EQ(sim::body_part_at({-0.8, 1.33, 0}), sim::BodyPart::kRightHand);
  EXPECT_EQ(sim::body_part_at({0.0, 1.6, 0}), sim::BodyPart::kHead);
}

TEST(Performer, SkinWeightsArePartitionsOfUnityOnTheRightJoints) {
  const auto& p = small_performer();
  surface::validate_weights(p.weights, p.mesh.vertex_count(), p.skeleton.size());
  const int left_hand = p.skeleton.find("LeftHand");
  const int left_fore = p.skeleton.find("LeftForeArm");
  for (int i = 0; i < p.mesh.vertex_count(); ++i) {
    EXPECT_LE(p.weights.row(i).nonZeros(), 4);
    for (surface::SkinWeights::InnerIterator it(p.weights, i); it; ++it) {
      EXPECT_FALSE(p.skeleton.joint(static_cast<int>(it.col())).is_end_site);
    }
    const double x = p.mesh.V(i, 0);
    if (x > 0.82) {
      const double hand = p.weights.coeff(i, left_hand) +
                          p.weights.coeff(i, p.skeleton.find("LeftFingerBase")) +
                          p.weights.coeff(i, p.skeleton.find("LThumb"));
      EXPECT_GT(hand, 0.9) << i;
    }
    if (x > 0.55 && x < 0.62) {
      EXPECT_GT(p.weights.coeff(i, left_fore), 0.9) << i;
    }
  }
}

TEST(Performer, IsDeterministic) {
  sim::PerformerOptions o;
  o.target_vertices = 1500;
  const auto a = sim::make_performer(o);
  const auto b = sim::make_performer(o);
  EXPECT_EQ(a.mesh.V, b.mesh.V);
  EXPECT_EQ(a.mesh.F, b.mesh.F);
}

TEST(Performer, RejectsOptionsOutOfRange) {
  sim::PerformerOptions o;
  o.target_vertices = 10;
  EXPECT_THROW(sim::make_performer(o), std::invalid_argument);
  o = {};
  o.blend = 1.0;
  EXPECT_THROW(sim::make_performer(o), std::invalid_argument);
  EXPECT_THROW(sim::performer_motion(-1, 120), std::invalid_argument);
  EXPECT_THROW(sim::performer_motion(1, 0), std::invalid_argument);
}

TEST(PerformerMotion, JumpsSwingsAndStaysContinuous) {
  const auto clip = sim::performer_motion(8.0, 120.0);
  ASSERT_EQ(clip.frame_count(), 960);
  ASSERT_EQ(clip.channels.cols(), clip.skeleton.channel_count());
  double min_y = 1e9, max_y = -1e9;
  const int lhand = clip.skeleton.find("LeftHand");
  double max_hand = -1e9, min_hand = 1e9;
  for (int t = 0; t < clip.frame_count(); ++t) {
    const auto P = motion::joint_positions(clip.skeleton, clip.frame(t));
    min_y = std::min(min_y, P(0, 1));
    max_y = std::max(max_y, P(0, 1));
    max_hand = std::max(max_hand, P(lhand, 1));
    min_hand = std::min(min_hand, P(lhand, 1));
    if (t > 0) {
      const auto Q = motion::joint_positions(clip.skeleton, clip.frame(t - 1));
      // No teleports: at 120 Hz nothing moves more than 8 cm (9.6 m/s) between frames.
      EXPECT_LT((P - Q).rowwise().norm().maxCoeff(), 0.08) << "frame " << t;
    }
  }
  EXPECT_GT(max_y, 0.95 + 0.25) << "jumps";
  EXPECT_LT(min_y, 0.95 - 0.1) << "crouches";
  EXPECT_GT(max_hand, 1.6) << "arms thrown up";
  EXPECT_LT(min_hand, 1.0) << "arms relaxed";
}

TEST(PerformerSkeleton, MatchesTheCmuCgspeedHierarchy) {
  const auto file = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!file) GTEST_SKIP() << test::skip_reason();
  // A minimal reading of the HIERARCHY block (names and parents), independent of core/motion.
  std::ifstream in(*file);
  std::string line;
  std::vector<std::pair<std::string, std::string>> cmu;  // (name, parent)
  std::vector<std::string> stack;
  std::string pending;
  const std::regex joint(R"(^\s*(ROOT|JOINT)\s+(\S+))"), end(R"(^\s*End\s+Site)");
  while (std::getline(in, line)) {
    std::smatch m;
    if (line.find("MOTION") == 0) break;
    if (std::regex_search(line, m, joint)) {
      pending = m[2];
      cmu.emplace_back(pending, stack.empty() ? "" : stack.back());
    } else if (std::regex_search(line, m, end)) {
      pending = "End Site";
    } else if (line.find('{') != std::string::npos) {
      stack.push_back(pending);
    } else if (line.find('}') != std::string::npos) {
      stack.pop_back();
    }
  }
  ASSERT_EQ(cmu.size(), 31u);
  const auto s = sim::performer_skeleton();
  std::vector<std::pair<std::string, std::string>> ours;
  for (const auto& j : s.joints()) {
    if (j.is_end_site) continue;
    ours.emplace_back(j.name, j.parent < 0 ? "" : s.joint(j.parent).name);
  }
  EXPECT_EQ(ours, cmu);
}

// The daemon's performer.seed: 1 is the reference clip; other seeds give other performances
// (start in the cycle, direction, radius, stride), the same for the same seed.
TEST(PerformerMotion, SeedVariesThePerformance) {
  const motion::MotionClip ref = sim::performer_motion(3.0, 60.0);
  EXPECT_TRUE(ref.channels.isApprox(sim::performer_motion(3.0, 60.0, 1).channels, 0.0));
  const motion::MotionClip a = sim::performer_motion(3.0, 60.0, 2);
  EXPECT_TRUE(a.channels.isApprox(sim::performer_motion(3.0, 60.0, 2).channels, 0.0));
  ASSERT_EQ(a.channels.rows(), ref.channels.rows());
  // A different root path (positions in metres).
  EXPECT_GT((a.channels.leftCols(3) - ref.channels.leftCols(3)).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_GT((sim::performer_motion(3.0, 60.0, 3).channels.leftCols(3) - a.channels.leftCols(3))
                .cwiseAbs()
                .maxCoeff(),
            0.05);
  // Still on the floor and on a circle of at most 1 m radius around (0, 0, -r).
  for (Eigen::Index t = 0; t < a.channels.rows(); ++t) {
    EXPECT_LE(std::abs(a.channels(t, 0)), 1.0 + 1e-9);
    EXPECT_LE(a.channels(t, 2), 1e-9);
    EXPECT_GE(a.channels(t, 2), -2.0 - 1e-9);
  }
}

// The daemon's performer.subdivisions: refinement levels of about 4x the vertices each.
TEST(Performer, SubdivisionsRefineTheTemplate) {
  EXPECT_EQ(sim::performer_options_for_subdivisions(1).target_vertices,
            sim::PerformerOptions{}.target_vertices);
  const int n0 =
      sim::make_performer(sim::performer_options_for_subdivisions(0)).mesh.vertex_count();
  const int n2 =
      sim::make_performer(sim::performer_options_for_subdivisions(2)).mesh.vertex_count();
  EXPECT_NEAR(n0, 1500, 0.15 * 1500);
  EXPECT_NEAR(n2, 24000, 0.15 * 24000);
  EXPECT_EQ(sim::performer_options_for_subdivisions(3).target_vertices, 80000);
  EXPECT_THROW(sim::performer_options_for_subdivisions(4), std::invalid_argument);
  EXPECT_THROW(sim::performer_options_for_subdivisions(-1), std::invalid_argument);
}
