#include "core/surface/grid_multigrid.hpp"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>

#include <stdexcept>

namespace toonstage::surface {
namespace {

// One grid of the hierarchy. Unknowns are numbered red ((i+j+k) even) first, so each half of a
// Gauss-Seidel sweep is one contiguous range whose neighbours are all of the other colour.
// Arrays over a level hold (n + 1) rows of `width` values: row n stays zero and stands for every
// neighbour that is not an unknown, so the stencil loops need no branch.
struct Level {
  std::int64_t nx = 0, ny = 0, nz = 0;
  std::vector<std::int32_t> lattice;  // lattice id -> unknown, or -1
  std::vector<std::int64_t> site;     // unknown -> lattice id
  std::int32_t n = 0, nred = 0;
  std::vector<std::array<std::int32_t, 6>> nb;
  // Transfer to the next coarser level, CSR over this level's unknowns: the coarse unknowns a
  // fine one restricts to and its trilinear weight there (a product of 1 or 1/2 per axis).
  std::vector<std::int32_t> tstart, tcoarse;
  std::vector<double> tweight;
};

Level make_level(std::int64_t nx, std::int64_t ny, std::int64_t nz, const std::vector<char>& mask,
                 const std::vector<std::uint8_t>* cut = nullptr) {
  Level L;
  L.nx = nx;
  L.ny = ny;
  L.nz = nz;
  L.lattice.assign(static_cast<std::size_t>(nx * ny * nz), -1);
  for (int colour = 0; colour < 2; ++colour) {
    for (std::int64_t k = 0; k < nz; ++k) {
      for (std::int64_t j = 0; j < ny; ++j) {
        for (std::int64_t i = 0; i < nx; ++i) {
          const std::int64_t id = i + nx * (j + ny * k);
          if (!mask[static_cast<std::size_t>(id)] || ((i + j + k) & 1) != colour) continue;
          L.lattice[static_cast<std::size_t>(id)] = L.n++;
          L.site.push_back(id);
        }
      }
    }
    if (colour == 0) L.nred = L.n;
  }
  L.nb.resize(static_cast<std::size_t>(L.n));
  for (std::int32_t p = 0; p < L.n; ++p) {
    const std::int64_t id = L.site[static_cast<std::size_t>(p)];
    const std::int64_t i = id % nx, j = (id / nx) % ny, k = id / (nx * ny);
    const std::int64_t q[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                                  {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
    for (int d = 0; d < 6; ++d) {
      const auto [a, b, c] = q[d];
      std::int32_t v = -1;
      const bool open = !cut || ((*cut)[static_cast<std::size_t>(id)] & (1u << d)) == 0;
      if (open && a >= 0 && b >= 0 && c >= 0 && a < nx && b < ny && c < nz)
        v = L.lattice[static_cast<std::size_t>(a + nx * (b + ny * c))];
      L.nb[static_cast<std::size_t>(p)][static_cast<std::size_t>(d)] = v >= 0 ? v : L.n;
    }
  }
  return L;
}

// The coarse points a fine index restricts to along one axis: itself halved when even, both
// halves (weight 1/2 each) when odd.
int axis_targets(std::int64_t i, std::int64_t out[2], double w[2]) {
  if ((i & 1) == 0) {
    out[0] = i / 2;
    w[0] = 1.0;
    return 1;
  }
  out[0] = (i - 1) / 2;
  out[1] = (i + 1) / 2;
  w[0] = w[1] = 0.5;
  return 2;
}

// Builds the next coarser level of `f` and f's transfer lists to it.
Level coarsen(Level& f) {
  const std::int64_t nx = f.nx / 2 + 1, ny = f.ny / 2 + 1, nz = f.nz / 2 + 1;
  auto for_targets = [&](std::int32_t p, auto&& fn) {
    const std::int64_t id = f.site[static_cast<std::size_t>(p)];
    std::int64_t ti[2], tj[2], tk[2];
    double wi[2], wj[2], wk[2];
    const int ni = axis_targets(id % f.nx, ti, wi), nj = axis_targets((id / f.nx) % f.ny, tj, wj),
              nk = axis_targets(id / (f.nx * f.ny), tk, wk);
    for (int c = 0; c < nk; ++c) {
      for (int b = 0; b < nj; ++b) {
        for (int a = 0; a < ni; ++a) fn(ti[a] + nx * (tj[b] + ny * tk[c]), wi[a] * wj[b] * wk[c]);
      }
    }
  };
  std::vector<char> mask(static_cast<std::size_t>(nx * ny * nz), 0);
  for (std::int32_t p = 0; p < f.n; ++p) {
    const std::int64_t id = f.site[static_cast<std::size_t>(p)];
    const std::int64_t i = id % f.nx, j = (id / f.nx) % f.ny, k = id / (f.nx * f.ny);
    if ((i & 1) == 0 && (j & 1) == 0 && (k & 1) == 0)
      mask[static_cast<std::size_t>(i / 2 + nx * (j / 2 + ny * (k / 2)))] = 1;
  }
  Level c = make_level(nx, ny, nz, mask);
  f.tstart.assign(static_cast<std::size_t>(f.n) + 1, 0);
  f.tcoarse.clear();
  f.tweight.clear();
  for (std::int32_t p = 0; p < f.n; ++p) {
    for_targets(p, [&](std::int64_t id, double w) {
      const std::int32_t q = c.lattice[static_cast<std::size_t>(id)];
      if (q < 0) return;  // a coarse Dirichlet point
      f.tcoarse.push_back(q);
      f.tweight.push_back(w);
    });
    f.tstart[static_cast<std::size_t>(p) + 1] = static_cast<std::int32_t>(f.tcoarse.size());
  }
  return c;
}

using Clock = std::chrono::steady_clock;

}  // namespace

// One thread's buffers for a block of W columns (the hierarchy itself is shared, read-only).
struct Workspace {
  // Per level below the finest: right-hand side, solution and residual scratch, in float: the
  // V-cycle only preconditions, so half the memory traffic costs nothing in the converged
  // answer (CG's own vectors stay double). Kept across blocks: fresh allocations of this size
  // cost more in page faults than the sweeps.
  std::vector<std::vector<float>> b, x, r;
  std::vector<float> rf, zf, sf;               // the finest level's V-cycle in float
  std::vector<double> cg_x, cg_r, cg_p, cg_q;  // the finest level's CG vectors
  Eigen::MatrixXd coarse_b, coarse_x, out;
  int iterations = 0;
  double residual = 0;
};

struct GridMultigrid::Impl {
  MultigridOptions options;
  std::vector<Level> levels;
  std::vector<std::int32_t> perm;  // caller's unknown (lattice order) -> finest-level unknown
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> coarse;
  MultigridStats stats;

  // The W values of point p's six stencil neighbours (a point outside the interior: the zero row).
  template <int W, typename T>
  static std::array<const T*, 6> neighbours(const Level& L, std::int32_t p, const T* x) {
    const auto& q = L.nb[static_cast<std::size_t>(p)];
    std::array<const T*, 6> n;
    for (std::size_t k = 0; k < 6; ++k) n[k] = x + std::size_t(q[k]) * W;
    return n;
  }

  template <int W, typename T>
  static void half_sweep(const Level& L, std::int32_t begin, std::int32_t end, const T* b, T* x) {
    for (std::int32_t p = begin; p < end; ++p) {
      const auto [n0, n1, n2, n3, n4, n5] = neighbours<W>(L, p, static_cast<const T*>(x));
      const T* bp = b + std::size_t(p) * W;
      T t[W];
      for (int c = 0; c < W; ++c)
        t[c] = (bp[c] + n0[c] + n1[c] + n2[c] + n3[c] + n4[c] + n5[c]) * T(1.0 / 6.0);
      std::copy(t, t + W, x + std::size_t(p) * W);
    }
  }

  // kResidual: y = b - L x; else y = L x.
  template <int W, bool kResidual, typename T>
  static void stencil(const Level& L, const T* b, const T* x, T* y) {
    for (std::int32_t p = 0; p < L.n; ++p) {
      const auto [n0, n1, n2, n3, n4, n5] = neighbours<W>(L, p, x);
      const T* xp = x + std::size_t(p) * W;
      T* yp = y + std::size_t(p) * W;
      if constexpr (kResidual) {
        const T* bp = b + std::size_t(p) * W;
        for (int c = 0; c < W; ++c)
          yp[c] = bp[c] - T(6) * xp[c] + n0[c] + n1[c] + n2[c] + n3[c] + n4[c] + n5[c];
      } else {
        for (int c = 0; c < W; ++c)
          yp[c] = T(6) * xp[c] - n0[c] - n1[c] - n2[c] - n3[c] - n4[c] - n5[c];
      }
    }
  }

  // x = M^-1 b by one symmetric V-cycle from zero; `scratch` holds a residual of level l.
  template <int W>
  void vcycle(Workspace& ws, std::size_t l, const float* bl, float* xl, float* scratch) const {
    const Level& L = levels[l];
    const std::size_t rows = static_cast<std::size_t>(L.n) + 1;
    if (l + 1 == levels.size()) {
      ws.coarse_b.resize(L.n, W);
      for (std::int32_t p = 0; p < L.n; ++p) {
        for (int c = 0; c < W; ++c) ws.coarse_b(p, c) = bl[std::size_t(p) * W + std::size_t(c)];
      }
      ws.coarse_x = coarse.solve(ws.coarse_b);
      for (std::int32_t p = 0; p < L.n; ++p) {
        for (int c = 0; c < W; ++c)
          xl[std::size_t(p) * W + std::size_t(c)] = static_cast<float>(ws.coarse_x(p, c));
      }
      std::fill(xl + std::size_t(L.n) * W, xl + rows * W, 0.0f);
      return;
    }
    std::fill(xl, xl + rows * W, 0.0f);
    for (int s = 0; s < options.smoothing; ++s) {
      half_sweep<W>(L, 0, L.nred, bl, xl);
      half_sweep<W>(L, L.nred, L.n, bl, xl);
    }
    stencil<W, true>(L, bl, xl, scratch);
    const Level& C = levels[l + 1];
    float* bc = ws.b[l + 1].data();
    float* xc = ws.x[l + 1].data();
    std::fill(bc, bc + (std::size_t(C.n) + 1) * W, 0.0f);
    // Full weighting is P^T / 8; the coarse stencil sees (2h)^2 = 4 h^2, so the coarse
    // right-hand side is 4 P^T r / 8.
    for (std::int32_t p = 0; p < L.n; ++p) {
      const float* rp = scratch + std::size_t(p) * W;
      for (auto t = L.tstart[std::size_t(p)]; t < L.tstart[std::size_t(p) + 1]; ++t) {
        const auto w = static_cast<float>(0.5 * L.tweight[std::size_t(t)]);
        float* bq = bc + std::size_t(L.tcoarse[std::size_t(t)]) * W;
        for (int c = 0; c < W; ++c) bq[c] += w * rp[c];
      }
    }
    vcycle<W>(ws, l + 1, bc, xc, ws.r[l + 1].data());
    for (std::int32_t p = 0; p < L.n; ++p) {
      float* xp = xl + std::size_t(p) * W;
      for (auto t = L.tstart[std::size_t(p)]; t < L.tstart[std::size_t(p) + 1]; ++t) {
        const auto w = static_cast<float>(L.tweight[std::size_t(t)]);
        const float* xq = xc + std::size_t(L.tcoarse[std::size_t(t)]) * W;
        for (int c = 0; c < W; ++c) xp[c] += w * xq[c];
      }
    }
    for (int s = 0; s < options.smoothing; ++s) {
      half_sweep<W>(L, L.nred, L.n, bl, xl);
      half_sweep<W>(L, 0, L.nred, bl, xl);
    }
  }

  // z = M^-1 r through the float hierarchy.
  template <int W>
  void precondition(Workspace& ws, const double* r) const {
    const std::size_t len = std::size_t(levels[0].n) * W;
    for (std::size_t i = 0; i < len; ++i) ws.rf[i] = static_cast<float>(r[i]);
    vcycle<W>(ws, 0, ws.rf.data(), ws.zf.data(), ws.sf.data());
  }

  template <int W, typename A, typename B>
  static void dot(std::int32_t n, const A* a, const B* b, double* out) {
    double acc[W] = {};
    for (std::size_t i = 0; i < std::size_t(n) * W; i += W) {
      for (int c = 0; c < W; ++c) acc[c] += double(a[i + std::size_t(c)]) * b[i + std::size_t(c)];
    }
    std::copy(acc, acc + W, out);
  }

  // Flexible (Polak-Ribiere) CG on one block: the float V-cycle is not exactly the same linear
  // map at every step, and this form of beta tolerates that. `ws.cg_r` holds the right-hand
  // side on entry (internal layout), ws.cg_x the solution on return.
  template <int W>
  void cg(Workspace& ws) const {
    const Level& L = levels[0];
    const std::int32_t n = L.n;
    const std::size_t len = std::size_t(n) * W, rows = std::size_t(n) + 1;
    for (auto* v : {&ws.cg_p, &ws.cg_q, &ws.cg_x}) v->assign(rows * W, 0.0);
    for (auto* v : {&ws.rf, &ws.zf, &ws.sf}) v->assign(rows * W, 0.0f);
    double* x = ws.cg_x.data();
    double* r = ws.cg_r.data();
    double* pv = ws.cg_p.data();
    double* q = ws.cg_q.data();
    const float* z = ws.zf.data();
    double bnorm[W], rz[W], pq[W], alpha[W], beta[W], rn[W], rz_new[W], zq[W];
    bool active[W];
    dot<W>(n, r, r, bnorm);
    bool any = false;
    for (int c = 0; c < W; ++c) {
      bnorm[c] = std::sqrt(bnorm[c]);
      active[c] = bnorm[c] > 0;
      any = any || active[c];
    }
    if (!any) return;
    precondition<W>(ws, r);
    for (std::size_t i = 0; i < len; ++i) pv[i] = z[i];
    dot<W>(n, r, z, rz);
    int it = 0;
    double worst = 0;
    while (true) {
      stencil<W, false>(L, static_cast<const double*>(nullptr), pv, q);
      dot<W>(n, pv, q, pq);
      for (int c = 0; c < W; ++c) {
        if (active[c] && !(pq[c] > 0)) active[c] = false;  // breakdown: keep what we have
        alpha[c] = active[c] ? rz[c] / pq[c] : 0.0;
        rn[c] = 0;
      }
      for (std::size_t i = 0; i < len; i += W) {
        for (int c = 0; c < W; ++c) {
          x[i + std::size_t(c)] += alpha[c] * pv[i + std::size_t(c)];
          const double v = r[i + std::size_t(c)] - alpha[c] * q[i + std::size_t(c)];
          r[i + std::size_t(c)] = v;
          rn[c] += v * v;
        }
      }
      ++it;
      any = false;
      worst = 0;
      for (int c = 0; c < W; ++c) {
        if (bnorm[c] == 0) continue;
        const double rel = std::sqrt(rn[c]) / bnorm[c];
        worst = std::max(worst, rel);
        if (active[c] && rel <= options.tolerance) active[c] = false;
        any = any || active[c];
      }
      if (!any || it >= options.max_iterations) break;
      precondition<W>(ws, r);
      // <z', r' - r> = -alpha <z', q>, so one pass gives both dot products.
      for (int c = 0; c < W; ++c) rz_new[c] = zq[c] = 0;
      for (std::size_t i = 0; i < len; i += W) {
        for (int c = 0; c < W; ++c) {
          rz_new[c] += double(z[i + std::size_t(c)]) * r[i + std::size_t(c)];
          zq[c] += double(z[i + std::size_t(c)]) * q[i + std::size_t(c)];
        }
      }
      for (int c = 0; c < W; ++c) {
        beta[c] = active[c] && rz[c] != 0 ? -alpha[c] * zq[c] / rz[c] : 0.0;
        rz[c] = rz_new[c];
      }
      for (std::size_t i = 0; i < len; i += W) {
        for (int c = 0; c < W; ++c)
          pv[i + std::size_t(c)] = z[i + std::size_t(c)] + beta[c] * pv[i + std::size_t(c)];
      }
    }
    ws.iterations = std::max(ws.iterations, it);
    ws.residual = std::max(ws.residual, worst);
  }

  // Columns [c0, c0 + w) of B (w <= W) into ws.out (#unknowns by w, caller's numbering).
  template <int W>
  void solve_block(Workspace& ws, const Eigen::SparseMatrix<double>& B, Eigen::Index c0,
                   int w) const {
    const std::size_t rows = static_cast<std::size_t>(levels[0].n) + 1;
    for (std::size_t l = 1; l < levels.size(); ++l) {
      const std::size_t lr = static_cast<std::size_t>(levels[l].n) + 1;
      for (auto* v : {&ws.b[l], &ws.x[l], &ws.r[l]}) v->assign(lr * W, 0.0f);
    }
    ws.cg_r.assign(rows * W, 0.0);
    for (int c = 0; c < w; ++c) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(B, c0 + c); it; ++it)
        ws.cg_r[std::size_t(perm[std::size_t(it.row())]) * W + std::size_t(c)] = it.value();
    }
    cg<W>(ws);
    ws.out.resize(B.rows(), w);
    for (std::size_t u = 0; u < perm.size(); ++u) {
      for (int c = 0; c < w; ++c)
        ws.out(Eigen::Index(u), c) = ws.cg_x[std::size_t(perm[u]) * W + std::size_t(c)];
    }
  }
};

GridMultigrid::GridMultigrid(const Eigen::Vector3i& dims, const std::vector<char>& inside,
                             const MultigridOptions& options, const std::vector<std::uint8_t>& cut)
    : impl_(std::make_unique<Impl>()) {
  const auto t0 = Clock::now();
  if (options.tolerance <= 0 || options.max_iterations < 1 || options.smoothing < 1 ||
      options.coarsest < 1 || options.block < 1) {
    throw std::invalid_argument("multigrid: bad options");
  }
  if (dims.minCoeff() < 3 || static_cast<std::size_t>(dims.prod()) != inside.size() ||
      (!cut.empty() && cut.size() != inside.size())) {
    throw std::invalid_argument("multigrid: the mask does not match the grid");
  }
  impl_->options = options;
  auto& levels = impl_->levels;
  levels.push_back(make_level(dims.x(), dims.y(), dims.z(), inside, cut.empty() ? nullptr : &cut));
  if (levels[0].n == 0) throw std::invalid_argument("multigrid: no unknown");
  for (std::int64_t k = 0; k < dims.z(); ++k) {
    for (std::int64_t j = 0; j < dims.y(); ++j) {
      for (std::int64_t i = 0; i < dims.x(); ++i) {
        const std::int64_t id = i + dims.x() * (j + dims.y() * k);
        if (!inside[std::size_t(id)]) continue;
        if (i == 0 || j == 0 || k == 0 || i + 1 == dims.x() || j + 1 == dims.y() ||
            k + 1 == dims.z()) {
          throw std::invalid_argument("multigrid: an unknown on the grid's outer layer");
        }
        impl_->perm.push_back(levels[0].lattice[std::size_t(id)]);
      }
    }
  }
  // Coarsen while a level is too large to factor cheaply and the grid can still halve.
  while (levels.back().n > options.coarsest && levels.size() < 16 &&
         std::min({levels.back().nx, levels.back().ny, levels.back().nz}) >= 5) {
    Level c = coarsen(levels.back());
    levels.push_back(std::move(c));
  }
  const Level& C = levels.back();
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(std::size_t(C.n) * 7);
  for (std::int32_t p = 0; p < C.n; ++p) {
    t.emplace_back(p, p, 6.0);
    for (const auto q : C.nb[std::size_t(p)])
      if (q < C.n) t.emplace_back(p, q, -1.0);
  }
  Eigen::SparseMatrix<double> A(C.n, C.n);
  A.setFromTriplets(t.begin(), t.end());
  impl_->coarse.compute(A);
  if (impl_->coarse.info() != Eigen::Success) {
    throw std::runtime_error("multigrid: the coarsest level's factorisation failed");
  }
  for (const auto& l : levels) impl_->stats.level_unknowns.push_back(l.n);
  impl_->stats.setup_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
}

GridMultigrid::~GridMultigrid() = default;

int GridMultigrid::unknowns() const {
  return impl_->levels[0].n;
}

const MultigridStats& GridMultigrid::stats() const {
  return impl_->stats;
}

void GridMultigrid::solve(const Eigen::SparseMatrix<double>& B, const BlockSink& sink) {
  if (B.rows() != unknowns()) throw std::invalid_argument("multigrid: B has the wrong rows");
  const Impl& m = *impl_;
  const int block = std::min(m.options.block, 16);
  const Eigen::Index blocks = (B.cols() + block - 1) / block;
  const int threads = static_cast<int>(std::min<Eigen::Index>(
      blocks, m.options.threads > 0 ? m.options.threads
                                    : std::max(1u, std::thread::hardware_concurrency())));
  std::atomic<Eigen::Index> next{0};
  std::mutex mutex;  // serialises the sink and the statistics
  std::exception_ptr failure;
  auto work = [&] {
    try {
      Workspace ws;
      ws.b.resize(m.levels.size());
      ws.x.resize(m.levels.size());
      ws.r.resize(m.levels.size());
      for (Eigen::Index bi; (bi = next.fetch_add(1)) < blocks;) {
        const Eigen::Index c0 = bi * block;
        const int w = static_cast<int>(std::min<Eigen::Index>(block, B.cols() - c0));
        // The kernels are compiled for a few widths; a narrower block is padded with zero
        // columns.
        if (w <= 4)
          m.solve_block<4>(ws, B, c0, w);
        else if (w <= 8)
          m.solve_block<8>(ws, B, c0, w);
        else
          m.solve_block<16>(ws, B, c0, w);
        const std::lock_guard<std::mutex> lock(mutex);
        sink(c0, ws.out);
      }
      const std::lock_guard<std::mutex> lock(mutex);
      impl_->stats.iterations = std::max(impl_->stats.iterations, ws.iterations);
      impl_->stats.residual = std::max(impl_->stats.residual, ws.residual);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(mutex);
      if (!failure) failure = std::current_exception();
      next = blocks;
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

void GridMultigrid::solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X) {
  X.resize(B.rows(), B.cols());
  solve(Eigen::SparseMatrix<double>(B.sparseView()),
        [&](Eigen::Index c0, const Eigen::MatrixXd& Xb) { X.middleCols(c0, Xb.cols()) = Xb; });
}

}  // namespace toonstage::surface
