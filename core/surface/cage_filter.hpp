#pragma once
// The cage filter (paper §4.1, Fig. 7/8): the cartoon animation filter applied to cage-handle
// trajectories instead of the dense surface.
//
// Per frame t:
//   1. fit the handles:  c_t = argmin_c sum_i |v_i - sum_j w_ij c_j|^2 + lambda |c - c_{t-1}|^2,
//      normal equations (W^T W + lambda I) c = W^T v + lambda c_{t-1}, factorised once at bind
//      time (m x m, m = #handles). lambda = regularisation * mean(diag W^T W): a small pull toward
//      the previous frame that keeps handles no vertex depends on from drifting (and makes the
//      system definite when a handle has no weight at all); default 1e-6. The first frame
//      after a (re)start iterates the solve to its fixed point, so streams start cleanly;
//   2. stream the 3m handle coordinates through filter::StreamingCartoonFilter (lookahead L);
//   3. rebuild frame t-L:
//        kPaper:            v~ = W c~                  (the paper's operator)
//        kDetailPreserving: v~ = v + W (c~ - c)        (default: adds only the filtered change
//                                                       of the handles, so whatever W c cannot
//                                                       represent, e.g. wrinkles, is kept)
//      Both agree when the fit is exact; their difference is the fit residual v - W c.
// The per-frame path allocates nothing after construction (buffers for L+1 frames are kept).
#include "core/filter/cartoon_filter.hpp"
#include "core/surface/cage_weights.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace toonstage::surface {

enum class CageFilterVariant { kPaper, kDetailPreserving };
const char* to_string(CageFilterVariant v);  // "paper", "detail"
// Parses "paper" / "detail" (also "detail-preserving"); throws std::invalid_argument otherwise.
CageFilterVariant parse_cage_filter_variant(const std::string& name);

struct CageFilterParams {
  filter::CartoonFilterParams filter;
  CageFilterVariant variant = CageFilterVariant::kDetailPreserving;
  double regularisation = 1e-6;  // relative to mean(diag W^T W); range [0, 1]
};

// Least-squares handle fit with a prefactorised normal matrix.
class CageFit {
 public:
  // W: #V by m; rest_cage: m by 3 (the initial "previous frame").
  CageFit(const CageWeights& W, const Eigen::MatrixXd& rest_cage, double regularisation);
  // Fits C (m by 3) to V (#V by 3) and returns the RMS residual |v - W c| over the vertices
  // (from the normal equations, so it resolves residuals down to ~1e-7 of the mesh's size).
  double fit(const Eigen::MatrixXd& V, Eigen::MatrixXd& C);
  void reset(const Eigen::MatrixXd& cage);
  double lambda() const { return lambda_; }
  const CageWeights& weights() const { return W_; }

 private:
  CageWeights W_;
  Eigen::SparseMatrix<double, Eigen::ColMajor, int> Wt_;  // W^T, for W^T v
  Eigen::LLT<Eigen::MatrixXd> llt_;
  double lambda_ = 0;
  bool warm_ = false;
  Eigen::MatrixXd gram_;  // W^T W (for the residual)
  Eigen::MatrixXd prev_, rhs_, gram_c_;
};

// V = W C, into a preallocated V.
void rebuild(const CageWeights& W, const Eigen::MatrixXd& C, Eigen::MatrixXd& V);

// Cage-based cosine interpolation of an in-between frame (§4.1): alpha in [0, pi/2] goes from
// c0 to c1 as out = cos^2(alpha) c0 + sin^2(alpha) c1, whose rate is zero at both ends, so
// consecutive in-betweens join without a velocity kink at the key frames.
void cosine_interpolate(const Eigen::MatrixXd& c0, const Eigen::MatrixXd& c1, double alpha,
                        Eigen::MatrixXd& out);

class CageFilter {
 public:
  CageFilter(const CageWeights& W, const Eigen::MatrixXd& rest_cage, double rate_hz,
             const CageFilterParams& params);

  int lookahead_frames() const { return filter_.lookahead_frames(); }
  const CageFilterParams& params() const { return params_; }
  int handle_count() const { return static_cast<int>(rest_.rows()); }

  // Adds frame t (V: #V by 3). When frame output_frame() is ready, writes it to V_out and
  // returns true.
  bool push(const Eigen::MatrixXd& V, Eigen::MatrixXd& V_out);
  // End of stream: emits the remaining frames one per call, false when none is left.
  bool drain(Eigen::MatrixXd& V_out);
  std::int64_t output_frame() const { return filter_.output_frame(); }

  // Takes effect at the next push (see StreamingCartoonFilter::set_params); the regulariser is
  // fixed at construction.
  void set_params(const CageFilterParams& params);
  void reset();

  double last_residual() const { return residual_; }            // RMS fit residual of frame t
  const Eigen::MatrixXd& fitted_handles() const { return c_; }  // c_t, m by 3
  // Filtered handles c~ of output_frame(), m by 3.
  const Eigen::MatrixXd& filtered_handles() const { return c_filtered_; }

 private:
  void ensure_history(int frames);
  void emit(Eigen::MatrixXd& V_out);

  CageFit fit_;
  Eigen::MatrixXd rest_;
  CageFilterParams params_;
  filter::StreamingCartoonFilter filter_;
  double residual_ = 0;
  Eigen::MatrixXd c_, c_filtered_, delta_, rebuilt_;
  std::vector<double> in_, out_;
  // Ring buffers of the last frames' input vertices and fitted handles (detail variant).
  std::vector<Eigen::MatrixXd> v_hist_, c_hist_;
  std::int64_t pushed_ = 0;
};

}  // namespace toonstage::surface
