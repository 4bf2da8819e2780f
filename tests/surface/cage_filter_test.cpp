#include "core/surface/cage_filter.hpp"

#include "core/surface/cage.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mean_value_coordinates.hpp"
#include "core/surface/skinning.hpp"
#include "sim/performer/performer.hpp"

#include <gtest/gtest.h>

#include <numbers>

using namespace toonstage;
using surface::CageFilterVariant;

namespace {

struct Bound {
  sim::Performer performer;
  surface::TriMesh cage;
  surface::CageWeights W;
};

const Bound& bound() {
  static const Bound b = [] {
    Bound r;
    sim::PerformerOptions o;
    o.target_vertices = 1500;
    r.performer = sim::make_performer(o);
    r.cage = surface::make_humanoid_cage(r.performer.mesh, r.performer.skeleton);
    r.W = surface::reduce_weights(surface::mean_value_coordinates(r.cage, r.performer.mesh.V), 16);
    return r;
  }();
  return b;
}

surface::CageFilterParams params(double amplitude, CageFilterVariant v) {
  surface::CageFilterParams p;
  p.filter.sigma_s = 0.05;
  p.filter.amplitude = amplitude;
  p.variant = v;
  return p;
}

// The performer translated along x by `offset`.
Eigen::MatrixXd shifted(double offset) {
  Eigen::MatrixXd V = bound().performer.mesh.V;
  V.col(0).array() += offset;
  return V;
}

}  // namespace

TEST(CageFit, RecoversTheCageThatMadeTheMesh) {
  const auto& b = bound();
  // A mesh made by W from a known (deformed) cage is fitted exactly.
  Eigen::MatrixXd C = b.cage.V;
  C.col(1) *= 1.3;
  C.col(0).array() += 0.2;
  const Eigen::MatrixXd V = b.W * C;
  surface::CageFit fit(b.W, b.cage.V, 0.0);
  Eigen::MatrixXd got;
  const double residual = fit.fit(V, got);
  // The reported residual comes from the normal equations (|V|^2 - 2<C, W^T V> + <C, W^T W C>),
  // so it bottoms out near sqrt(eps) * |v|; the reconstruction itself is exact.
  EXPECT_LT(residual, 1e-5);
  EXPECT_LT((b.W * got - V).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(CageFilter, ZeroAmplitudeIsTheIdentityForTheDetailVariant) {
  const auto& b = bound();
  surface::CageFilter f(b.W, b.cage.V, 120.0, params(0.0, CageFilterVariant::kDetailPreserving));
  Eigen::MatrixXd out;
  int emitted = 0;
  for (int t = 0; t < 40; ++t) {
    if (f.push(shifted(0.01 * t), out)) {
      ASSERT_LT((out - shifted(0.01 * f.output_frame())).cwiseAbs().maxCoeff(), 1e-9);
      ++emitted;
    }
  }
  while (f.drain(out)) {
    ASSERT_LT((out - shifted(0.01 * f.output_frame())).cwiseAbs().maxCoeff(), 1e-9);
    ++emitted;
  }
  EXPECT_EQ(emitted, 40);
}

TEST(CageFilter, ConstantVelocityPassesAndAStepOvershoots) {
  const auto& b = bound();
  for (auto variant : {CageFilterVariant::kPaper, CageFilterVariant::kDetailPreserving}) {
    auto p = params(1.0, variant);
    p.regularisation = 0;  // each frame's fit is then independent of the previous one
    surface::CageFilter f(b.W, b.cage.V, 120.0, p);
    surface::CageFit reference_fit(b.W, b.cage.V, 0.0);
    const int L = f.lookahead_frames();
    ASSERT_EQ(L, 18);  // ceil(3 * 0.05 * 120)
    // A ramp (constant velocity) passes through unchanged (up to the fit residual).
    Eigen::MatrixXd out;
    for (int t = 0; t < 60; ++t) {
      if (f.push(shifted(0.005 * t), out) && f.output_frame() > L) {
        // The paper's rebuild is W c (the fit, not the input); the detail variant the input.
        Eigen::MatrixXd ref = shifted(0.005 * f.output_frame()), C;
        if (variant == CageFilterVariant::kPaper) {
          reference_fit.fit(ref, C);
          ref = b.W * C;
        }
        ASSERT_LT((out - ref).cwiseAbs().maxCoeff(), 1e-6) << "frame " << f.output_frame();
      }
    }
    // A step of 0.1 m: the filtered mesh anticipates (moves back) before and overshoots after.
    f.reset();
    double min_dx = 0, max_dx = 0;
    for (int t = 0; t < 80; ++t) {
      if (f.push(shifted(t < 40 ? 0.0 : 0.1), out)) {
        const double dx = (out.col(0) - b.performer.mesh.V.col(0)).mean();
        min_dx = std::min(min_dx, dx);
        max_dx = std::max(max_dx, dx);
      }
    }
    while (f.drain(out)) {
      const double dx = (out.col(0) - b.performer.mesh.V.col(0)).mean();
      min_dx = std::min(min_dx, dx);
      max_dx = std::max(max_dx, dx);
    }
    // The LoG step response: dip and overshoot of about 0.242 * A * step each.
    EXPECT_NEAR(min_dx, -0.0242, 0.004) << surface::to_string(variant);
    EXPECT_NEAR(max_dx, 0.1242, 0.004) << surface::to_string(variant);
  }
}

TEST(CageFilter, MatchesTheBatchFilterOnHandles) {
  const auto& b = bound();
  const auto p = params(1.5, CageFilterVariant::kPaper);
  surface::CageFilter f(b.W, b.cage.V, 60.0, p);
  const auto clip = sim::performer_motion(1.5, 60.0);
  surface::Skinner skinner(b.performer.skeleton, b.performer.mesh.V, b.performer.weights);
  std::vector<Eigen::MatrixXd> frames;
  Eigen::MatrixXd handles(clip.frame_count(), 3 * b.cage.vertex_count());
  surface::CageFit fit(b.W, b.cage.V, p.regularisation);
  for (int t = 0; t < clip.frame_count(); ++t) {
    skinner.pose_from_frame(clip.frame(t));
    Eigen::MatrixXd V;
    skinner.skin(V);
    Eigen::MatrixXd C;
    fit.fit(V, C);
    for (int j = 0; j < C.rows(); ++j) handles.row(t).segment(3 * j, 3) = C.row(j);
    frames.push_back(V);
  }
  const Eigen::MatrixXd batch = filter::cartoon_filter(handles, 60.0, p.filter);
  Eigen::MatrixXd out;
  int checked = 0;
  auto check = [&] {
    const auto k = f.output_frame();
    Eigen::MatrixXd C(b.cage.vertex_count(), 3);
    for (int j = 0; j < C.rows(); ++j) C.row(j) = batch.row(k).segment(3 * j, 3);
    ASSERT_LT((out - b.W * C).cwiseAbs().maxCoeff(), 1e-9) << "frame " << k;
    ++checked;
  };
  for (const auto& V : frames) {
    if (f.push(V, out)) check();
    EXPECT_LT(f.last_residual(), 0.02);  // MVC with 16 handles per vertex fits a skinned pose
  }
  while (f.drain(out)) check();
  EXPECT_EQ(checked, clip.frame_count());
}

TEST(CageFilter, DetailPreservingKeepsWhatTheCageCannotRepresent) {
  const auto& b = bound();
  // A "wrinkle": a small high-frequency ripple on the surface the cage cannot reproduce.
  Eigen::MatrixXd wrinkled = b.performer.mesh.V;
  for (int i = 0; i < wrinkled.rows(); ++i) {
    wrinkled.row(i) += 0.004 * std::sin(80.0 * wrinkled(i, 1)) * b.performer.mesh.N.row(i);
  }
  double err[2] = {0, 0};
  for (int v = 0; v < 2; ++v) {
    const auto variant = v == 0 ? CageFilterVariant::kPaper : CageFilterVariant::kDetailPreserving;
    surface::CageFilter f(b.W, b.cage.V, 120.0, params(1.0, variant));
    Eigen::MatrixXd out;
    for (int t = 0; t < 30; ++t) {
      if (f.push(wrinkled, out)) err[v] = std::max(err[v], (out - wrinkled).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_GT(err[0], 0.001) << "the paper's rebuild smooths the wrinkle away";
  // (up to the regulariser's slow modes, 1000 times below the wrinkle)
  EXPECT_LT(err[1], 1e-5) << "the detail-preserving rebuild keeps it";
}

TEST(CageFilter, LongerLookaheadMidStreamKeepsHistory) {
  const auto& b = bound();
  surface::CageFilter f(b.W, b.cage.V, 120.0, params(0.0, CageFilterVariant::kDetailPreserving));
  Eigen::MatrixXd out;
  for (int t = 0; t < 30; ++t) {
    if (t == 10) {
      auto p = params(0.0, CageFilterVariant::kDetailPreserving);
      p.filter.sigma_s = 0.1;  // L 18 -> 36
      f.set_params(p);
    }
    if (f.push(shifted(0.01 * t), out)) {
      ASSERT_LT((out - shifted(0.01 * f.output_frame())).cwiseAbs().maxCoeff(), 1e-9);
    }
  }
  while (f.drain(out))
    ASSERT_LT((out - shifted(0.01 * f.output_frame())).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(CosineInterpolation, EndsAtTheKeysWithZeroRate) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2, 3), b = Eigen::MatrixXd::Ones(2, 3), out;
  surface::cosine_interpolate(a, b, 0.0, out);
  EXPECT_LT((out - a).norm(), 1e-15);
  surface::cosine_interpolate(a, b, std::numbers::pi / 2, out);
  EXPECT_LT((out - b).norm(), 1e-15);
  surface::cosine_interpolate(a, b, std::numbers::pi / 4, out);
  EXPECT_NEAR(out(0, 0), 0.5, 1e-15);
  Eigen::MatrixXd e0, e1;
  surface::cosine_interpolate(a, b, 1e-4, e0);
  surface::cosine_interpolate(a, b, std::numbers::pi / 2 - 1e-4, e1);
  EXPECT_LT(e0(0, 0), 1e-7);        // ~alpha^2 near the start
  EXPECT_GT(e1(0, 0), 1.0 - 1e-7);  // and near the end
}

TEST(CageFilter, RejectsMismatchedInput) {
  const auto& b = bound();
  EXPECT_THROW(surface::CageFit(b.W, b.cage.V.topRows(5), 1e-6), std::invalid_argument);
  surface::CageFit fit(b.W, b.cage.V, 1e-6);
  Eigen::MatrixXd C;
  EXPECT_THROW(fit.fit(b.performer.mesh.V.topRows(10), C), std::invalid_argument);
  EXPECT_THROW(surface::parse_cage_filter_variant("nope"), std::invalid_argument);
  EXPECT_EQ(surface::parse_cage_filter_variant("paper"), CageFilterVariant::kPaper);
}
