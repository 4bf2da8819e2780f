// The daemon's cage filter at its default resolution (surface.cage_resolution): the template is
// bound to the fitted humanoid cage as firmware-host/daemon/pipeline.cpp does it (2% margin,
// harmonic coordinates, 16 weights kept per vertex), and the handles of one leg must not move
// the other leg. On a coarse grid (16 cells: 11 cm, the feet's cages are 2.7 cm apart) the
// cell corners of one foot's vertices reach the other foot, and a kick of one leg drags the
// other.
#include "core/motion/skeleton.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/cage_weights.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "firmware-host/daemon/config.hpp"
#include "sim/performer/performer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

using namespace toonstage;

namespace {

struct Bound {
  sim::Performer performer;
  surface::TriMesh cage;
};

const Bound& daemon_template() {
  static const Bound b = [] {
    const host::DaemonConfig config;
    Bound r;
    r.performer =
        sim::make_performer(sim::performer_options_for_subdivisions(config.performer.subdivisions));
    const auto box = surface::bounds(r.performer.mesh.V);
    surface::HumanoidCageOptions co;
    co.margin = 0.02 * (box.row(1) - box.row(0)).maxCoeff();
    r.cage = surface::make_humanoid_cage(r.performer.mesh, r.performer.skeleton, co);
    return r;
  }();
  return b;
}

// The largest displacement of a vertex of one leg when every handle of the other leg moves by
// 1 (model units), through the daemon's reduced weights: max_i sum_{j in leg} w_ij.
struct Crosstalk {
  double left_to_right = 0, right_to_left = 0;
};

Crosstalk crosstalk(int resolution) {
  const auto& b = daemon_template();
  const auto& perf = b.performer;
  surface::HarmonicOptions ho;
  ho.resolution = resolution;
  const Eigen::MatrixXd W = surface::harmonic_coordinates(b.cage, perf.mesh.V, ho);
  const surface::CageWeights R = surface::reduce_weights(W, 16);
  // The legs are apart below the cage's crotch: the lowest cage vertex on an edge across the
  // body's midplane (the legs' rings keep to their side, the torso's rings span it). A leg's
  // handles and vertices are those below it, by side (the performer's left is +x).
  const Eigen::MatrixX3d J = motion::rest_positions(perf.skeleton);
  const double centre = J(perf.skeleton.find("Hips"), 0);
  double crotch = 1e300;
  for (int f = 0; f < b.cage.face_count(); ++f) {
    for (int e = 0; e < 3; ++e) {
      const int u = b.cage.F(f, e), v = b.cage.F(f, (e + 1) % 3);
      if ((b.cage.V(u, 0) - centre) * (b.cage.V(v, 0) - centre) < 0)
        crotch = std::min({crotch, b.cage.V(u, 1), b.cage.V(v, 1)});
    }
  }
  const double below_handles = crotch - 1e-9;
  std::vector<char> left_handle(static_cast<std::size_t>(b.cage.vertex_count()), 0),
      right_handle(left_handle);
  int nl = 0, nr = 0;
  for (int j = 0; j < b.cage.vertex_count(); ++j) {
    if (b.cage.V(j, 1) >= below_handles) continue;
    const bool left = b.cage.V(j, 0) > centre;
    (left ? left_handle : right_handle)[static_cast<std::size_t>(j)] = 1;
    ++(left ? nl : nr);
  }
  EXPECT_GT(nl, 8);
  EXPECT_GT(nr, 8);
  Crosstalk c;
  int vl = 0, vr = 0;
  for (int i = 0; i < R.outerSize(); ++i) {
    const auto part = perf.vertex_part[static_cast<std::size_t>(i)];
    const bool left = part == sim::BodyPart::kLeftLeg || part == sim::BodyPart::kLeftFoot;
    const bool right = part == sim::BodyPart::kRightLeg || part == sim::BodyPart::kRightFoot;
    if ((!left && !right) || perf.mesh.V(i, 1) >= crotch) continue;
    ++(left ? vl : vr);
    double s = 0;
    for (surface::CageWeights::InnerIterator it(R, i); it; ++it) {
      if ((left ? right_handle : left_handle)[static_cast<std::size_t>(it.col())]) s += it.value();
    }
    double& worst = left ? c.right_to_left : c.left_to_right;
    worst = std::max(worst, std::abs(s));
  }
  EXPECT_GT(vl, 100);
  EXPECT_GT(vr, 100);
  return c;
}

}  // namespace

TEST(LegSeparation, OneLegsHandlesDoNotMoveTheOtherLegAtTheDefaultResolution) {
  const int resolution = host::DaemonConfig{}.surface.cage_resolution;
  const Crosstalk c = crosstalk(resolution);
  // A 10 cm kick of one leg's handles moves the other leg by less than 0.1 mm.
  EXPECT_LT(c.left_to_right, 1e-3) << "at " << resolution << " cells";
  EXPECT_LT(c.right_to_left, 1e-3) << "at " << resolution << " cells";
  // A coarse grid does not separate them (one cell spans the gap between the feet), so the
  // check can fail.
  const Crosstalk coarse = crosstalk(16);
  EXPECT_GT(std::max(coarse.left_to_right, coarse.right_to_left), 1e-2);
  std::printf("leg crosstalk: %d cells %.3g / %.3g, 16 cells %.3g / %.3g\n", resolution,
              c.left_to_right, c.right_to_left, coarse.left_to_right, coarse.right_to_left);
}
