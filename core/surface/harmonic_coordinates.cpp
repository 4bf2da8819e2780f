#include "core/surface/harmonic_coordinates.hpp"

#include "core/common/log.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/grid_multigrid.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/SparseCore>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace toonstage::surface {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Grid {
  Eigen::Vector3d origin;
  double h = 0;
  std::int64_t nx = 0, ny = 0, nz = 0;
  std::int64_t size() const { return nx * ny * nz; }
  std::int64_t id(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return i + nx * (j + ny * k);
  }
  Eigen::Vector3d pos(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return origin + h * Eigen::Vector3d(double(i), double(j), double(k));
  }
};

// Inside test for all grid points: crossings of each grid row (a line along +x) with the cage,
// counted with the sign of the face's orientation (a winding number along the ray). The row is
// nudged off the grid by an irrational fraction of the spacing so it misses edges and vertices.
std::vector<char> classify(const TriMesh& cage, const Grid& g) {
  std::vector<char> inside(static_cast<std::size_t>(g.size()), 0);
  const double dy = 1e-4 * std::sqrt(2.0) * g.h, dz = 1e-4 * std::sqrt(3.0) * g.h;
  std::vector<std::pair<double, int>> hits;
  // Faces binned by grid row span in (y, z) to avoid testing every face for every row.
  std::vector<std::vector<int>> bins(static_cast<std::size_t>(g.ny * g.nz));
  for (int f = 0; f < cage.face_count(); ++f) {
    Eigen::Vector3d lo = cage.V.row(cage.F(f, 0)).transpose(), hi = lo;
    for (int k = 1; k < 3; ++k) {
      lo = lo.cwiseMin(cage.V.row(cage.F(f, k)).transpose());
      hi = hi.cwiseMax(cage.V.row(cage.F(f, k)).transpose());
    }
    const auto j0 = std::max<std::int64_t>(
        0, static_cast<std::int64_t>(std::floor((lo.y() - g.origin.y()) / g.h)));
    const auto j1 = std::min<std::int64_t>(
        g.ny - 1, static_cast<std::int64_t>(std::ceil((hi.y() - g.origin.y()) / g.h)));
    const auto k0 = std::max<std::int64_t>(
        0, static_cast<std::int64_t>(std::floor((lo.z() - g.origin.z()) / g.h)));
    const auto k1 = std::min<std::int64_t>(
        g.nz - 1, static_cast<std::int64_t>(std::ceil((hi.z() - g.origin.z()) / g.h)));
    for (auto k = k0; k <= k1; ++k) {
      for (auto j = j0; j <= j1; ++j) bins[static_cast<std::size_t>(j + g.ny * k)].push_back(f);
    }
  }
  for (std::int64_t k = 0; k < g.nz; ++k) {
    for (std::int64_t j = 0; j < g.ny; ++j) {
      const double y = g.origin.y() + g.h * double(j) + dy;
      const double z = g.origin.z() + g.h * double(k) + dz;
      hits.clear();
      for (int f : bins[static_cast<std::size_t>(j + g.ny * k)]) {
        const Eigen::Vector3d a = cage.V.row(cage.F(f, 0)).transpose();
        const Eigen::Vector3d b = cage.V.row(cage.F(f, 1)).transpose();
        const Eigen::Vector3d c = cage.V.row(cage.F(f, 2)).transpose();
        // 2D point-in-triangle in (y, z), then the x of the crossing.
        const double d = (b.y() - a.y()) * (c.z() - a.z()) - (c.y() - a.y()) * (b.z() - a.z());
        if (d == 0) continue;
        const double u = ((b.y() - y) * (c.z() - z) - (c.y() - y) * (b.z() - z)) / d;
        const double v = ((c.y() - y) * (a.z() - z) - (a.y() - y) * (c.z() - z)) / d;
        const double w = 1 - u - v;
        if (u < 0 || v < 0 || w < 0) continue;
        const double x = u * a.x() + v * b.x() + w * c.x();
        hits.emplace_back(x, d > 0 ? 1 : -1);  // sign of the normal's x component
      }
      std::sort(hits.begin(), hits.end());
      int wind = 0;
      std::size_t next = 0;
      for (std::int64_t i = 0; i < g.nx; ++i) {
        const double x = g.origin.x() + g.h * double(i);
        while (next < hits.size() && hits[next].first < x) wind -= hits[next++].second;
        inside[static_cast<std::size_t>(g.id(i, j, k))] = wind != 0 ? 1 : 0;
      }
    }
  }
  return inside;
}

void check_options(const HarmonicOptions& o) {
  if (o.resolution < 8 || o.resolution > 256) {
    throw std::invalid_argument("harmonic coordinates: resolution must be in [8, 256]");
  }
  if (o.padding < 1 || o.padding > 8) {
    throw std::invalid_argument("harmonic coordinates: padding must be in [1, 8]");
  }
  if (o.block < 1) throw std::invalid_argument("harmonic coordinates: block must be >= 1");
  if (!(o.tolerance > 0 && o.tolerance < 1e-2)) {
    throw std::invalid_argument("harmonic coordinates: tolerance must be in (0, 0.01)");
  }
}

// Faces near each grid point: those whose bounding box, grown by `reach`, holds the point. A
// segment from a grid point that crosses the cage within `reach` of it crosses one of these.
struct FaceIndex {
  std::vector<std::int32_t> start, faces;
  const std::int32_t* begin(std::int64_t p) const {
    return faces.data() + start[static_cast<std::size_t>(p)];
  }
  const std::int32_t* end(std::int64_t p) const {
    return faces.data() + start[static_cast<std::size_t>(p) + 1];
  }
};

FaceIndex index_faces(const TriMesh& cage, const Grid& g, double reach) {
  FaceIndex fi;
  fi.start.assign(static_cast<std::size_t>(g.size()) + 1, 0);
  const std::int64_t n[3] = {g.nx, g.ny, g.nz};
  auto range = [&](int f, std::int64_t lo[3], std::int64_t hi[3]) {
    Eigen::Vector3d a = cage.V.row(cage.F(f, 0)).transpose(), b = a;
    for (int k = 1; k < 3; ++k) {
      a = a.cwiseMin(cage.V.row(cage.F(f, k)).transpose());
      b = b.cwiseMax(cage.V.row(cage.F(f, k)).transpose());
    }
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::max<std::int64_t>(
          0, static_cast<std::int64_t>(std::ceil((a[d] - reach - g.origin[d]) / g.h)));
      hi[d] = std::min<std::int64_t>(
          n[d] - 1, static_cast<std::int64_t>(std::floor((b[d] + reach - g.origin[d]) / g.h)));
    }
  };
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::int32_t> fill;
    if (pass == 1) {
      for (std::size_t p = 0; p < static_cast<std::size_t>(g.size()); ++p)
        fi.start[p + 1] += fi.start[p];
      fi.faces.resize(static_cast<std::size_t>(fi.start.back()));
      fill.assign(fi.start.begin(), fi.start.end() - 1);
    }
    for (int f = 0; f < cage.face_count(); ++f) {
      std::int64_t lo[3], hi[3];
      range(f, lo, hi);
      for (auto k = lo[2]; k <= hi[2]; ++k) {
        for (auto j = lo[1]; j <= hi[1]; ++j) {
          for (auto i = lo[0]; i <= hi[0]; ++i) {
            const auto p = static_cast<std::size_t>(g.id(i, j, k));
            if (pass == 0)
              ++fi.start[p + 1];
            else
              fi.faces[static_cast<std::size_t>(fill[p]++)] = f;
          }
        }
      }
    }
  }
  return fi;
}

// The first crossing of the segment a -> b with one of the faces [begin, end): its face and
// the barycentric coordinates there (Moller-Trumbore, ends included).
bool first_crossing(const TriMesh& cage, const std::int32_t* begin, const std::int32_t* end,
                    const Eigen::Vector3d& a, const Eigen::Vector3d& b, int* face,
                    Eigen::Vector3d* bary) {
  const Eigen::Vector3d d = b - a;
  double best = 2.0;
  for (const std::int32_t* f = begin; f != end; ++f) {
    const Eigen::Vector3d p0 = cage.V.row(cage.F(*f, 0)).transpose();
    const Eigen::Vector3d e1 = cage.V.row(cage.F(*f, 1)).transpose() - p0;
    const Eigen::Vector3d e2 = cage.V.row(cage.F(*f, 2)).transpose() - p0;
    const Eigen::Vector3d pv = d.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-14 * e1.norm() * e2.norm() * d.norm()) continue;  // parallel
    const Eigen::Vector3d tv = a - p0;
    const double u = tv.dot(pv) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = d.dot(qv) / det;
    if (v < 0 || u + v > 1) continue;
    const double t = e2.dot(qv) / det;
    if (t < 0 || t > 1 || t >= best) continue;
    best = t;
    *face = *f;
    *bary = Eigen::Vector3d(1 - u - v, u, v);
  }
  return best <= 1.0;
}

}  // namespace

Eigen::MatrixXd harmonic_coordinates(const TriMesh& cage, const Eigen::MatrixXd& points,
                                     const HarmonicOptions& options, HarmonicReport* report) {
  check_options(options);
  if (cage.vertex_count() < 4 || cage.face_count() < 4) {
    throw std::invalid_argument("harmonic coordinates: the cage needs at least 4 faces");
  }
  const auto t_start = Clock::now();
  HarmonicReport rep;
  const int m = cage.vertex_count();
  Grid g;
  const Eigen::Vector3d lo = cage.V.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = cage.V.colwise().maxCoeff().transpose();
  g.h = (hi - lo).maxCoeff() / options.resolution;
  g.origin = lo - Eigen::Vector3d::Constant(options.padding * g.h);
  const Eigen::Vector3d ext = hi - lo;
  g.nx = static_cast<std::int64_t>(std::ceil(ext.x() / g.h)) + 1 + 2 * options.padding;
  g.ny = static_cast<std::int64_t>(std::ceil(ext.y() / g.h)) + 1 + 2 * options.padding;
  g.nz = static_cast<std::int64_t>(std::ceil(ext.z() / g.h)) + 1 + 2 * options.padding;
  rep.grid = Eigen::Vector3i(int(g.nx), int(g.ny), int(g.nz));
  rep.spacing = g.h;

  auto t0 = Clock::now();
  const std::vector<char> inside = classify(cage, g);
  // Index of every grid point: >= 0 unknown, <= -2 Dirichlet (-(2 + index)), -1 unused.
  std::vector<std::int64_t> index(static_cast<std::size_t>(g.size()), -1);
  std::int64_t unknowns = 0;
  for (std::int64_t p = 0; p < g.size(); ++p) {
    if (inside[static_cast<std::size_t>(p)]) index[static_cast<std::size_t>(p)] = unknowns++;
  }
  if (unknowns == 0) {
    throw std::invalid_argument(
        "harmonic coordinates: no grid point inside the cage (is it "
        "closed and outward-oriented? raise the resolution)");
  }
  std::vector<std::int64_t> dirichlet_points;
  auto mark_dirichlet = [&](std::int64_t p) {
    if (index[static_cast<std::size_t>(p)] != -1) return;
    index[static_cast<std::size_t>(p)] = -2 - static_cast<std::int64_t>(dirichlet_points.size());
    dirichlet_points.push_back(p);
  };
  for (std::int64_t k = 0; k < g.nz; ++k) {
    for (std::int64_t j = 0; j < g.ny; ++j) {
      for (std::int64_t i = 0; i < g.nx; ++i) {
        if (!inside[static_cast<std::size_t>(g.id(i, j, k))]) continue;
        for (int dk = -1; dk <= 1; ++dk) {
          for (int dj = -1; dj <= 1; ++dj) {
            for (int di = -1; di <= 1; ++di) {
              const std::int64_t a = i + di, b = j + dj, c = k + dk;
              if (a < 0 || b < 0 || c < 0 || a >= g.nx || b >= g.ny || c >= g.nz) continue;
              mark_dirichlet(g.id(a, b, c));
            }
          }
        }
      }
    }
  }
  // Corners of the cells holding the points.
  std::vector<std::array<std::int64_t, 3>> cell(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index r = 0; r < points.rows(); ++r) {
    const Eigen::Vector3d q = (points.row(r).transpose() - g.origin) / g.h;
    std::array<std::int64_t, 3> c{};
    const std::int64_t n[3] = {g.nx, g.ny, g.nz};
    for (int a = 0; a < 3; ++a) {
      c[static_cast<std::size_t>(a)] =
          std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(q[a])), 0, n[a] - 2);
    }
    cell[static_cast<std::size_t>(r)] = c;
    for (int corner = 0; corner < 8; ++corner) {
      mark_dirichlet(g.id(c[0] + (corner & 1), c[1] + ((corner >> 1) & 1), c[2] + (corner >> 2)));
    }
  }
  // Dirichlet values: the hat functions at the closest cage point.
  const auto nd = static_cast<Eigen::Index>(dirichlet_points.size());
  Eigen::SparseMatrix<double> D(nd, m);  // #dirichlet by #cage, 3 entries per row
  {
    std::vector<Eigen::Triplet<double>> t;
    t.reserve(static_cast<std::size_t>(3 * nd));
    for (Eigen::Index r = 0; r < nd; ++r) {
      const std::int64_t p = dirichlet_points[static_cast<std::size_t>(r)];
      const Eigen::Vector3d x = g.pos(p % g.nx, (p / g.nx) % g.ny, p / (g.nx * g.ny));
      int face = 0;
      surface_distance(cage.V, cage.F, x, &face);
      Eigen::Vector3d bary;
      closest_point_on_triangle(x, cage.V.row(cage.F(face, 0)).transpose(),
                                cage.V.row(cage.F(face, 1)).transpose(),
                                cage.V.row(cage.F(face, 2)).transpose(), &bary);
      for (int k = 0; k < 3; ++k) t.emplace_back(static_cast<int>(r), cage.F(face, k), bary[k]);
    }
    D.setFromTriplets(t.begin(), t.end());
  }
  rep.classify_seconds = seconds_since(t0);
  rep.unknowns = static_cast<int>(unknowns);
  rep.dirichlet = static_cast<int>(nd);

  // 7-point Laplacian on the unknowns. A stencil edge that crosses the cage is cut: the
  // neighbour's value is the cage's boundary function at the crossing (the hat functions of
  // the crossed face), whether the neighbour is outside or inside another part of the cage, so
  // two limbs closer than a cell (the legs) never share a value. An outside neighbour with no
  // crossing found (a tangent edge) keeps its closest-point value through Bc.
  t0 = Clock::now();
  const FaceIndex near = index_faces(cage, g, 2 * g.h);
  auto neighbour = [&](std::int64_t id, int d) {
    static constexpr int kStep[6][3] = {{-1, 0, 0}, {1, 0, 0},  {0, -1, 0},
                                        {0, 1, 0},  {0, 0, -1}, {0, 0, 1}};
    return id + kStep[d][0] + g.nx * (kStep[d][1] + g.ny * kStep[d][2]);
  };
  auto position = [&](std::int64_t id) {
    return g.pos(id % g.nx, (id / g.nx) % g.ny, id / (g.nx * g.ny));
  };
  // Crossings of each unknown's 6 edges, keyed by 6 * unknown + direction.
  struct Crossing {
    int face = 0;
    Eigen::Vector3d bary;
  };
  std::unordered_map<std::int64_t, Crossing> crossing;
  std::vector<std::uint8_t> cut(static_cast<std::size_t>(g.size()), 0);
  for (std::int64_t id = 0; id < g.size(); ++id) {
    const std::int64_t row = index[static_cast<std::size_t>(id)];
    if (row < 0 || near.begin(id) == near.end(id)) continue;
    for (int d = 0; d < 6; ++d) {
      Crossing c;
      if (first_crossing(cage, near.begin(id), near.end(id), position(id),
                         position(neighbour(id, d)), &c.face, &c.bary)) {
        crossing[6 * row + d] = c;
        cut[static_cast<std::size_t>(id)] |= static_cast<std::uint8_t>(1u << d);
      }
    }
  }
  // An edge between two unknowns is cut from both ends or neither (L stays symmetric): when
  // rounding finds the crossing from one end only (an edge through a cage edge or a grid point
  // on a face), the other end takes the same crossing.
  for (std::int64_t id = 0; id < g.size(); ++id) {
    const std::int64_t row = index[static_cast<std::size_t>(id)];
    if (row < 0) continue;
    for (int d = 0; d < 6; ++d) {
      const std::int64_t nid = neighbour(id, d);
      const std::int64_t col = index[static_cast<std::size_t>(nid)];
      const int back = d ^ 1;
      if (col < 0 || !(cut[static_cast<std::size_t>(id)] & (1u << d)) ||
          (cut[static_cast<std::size_t>(nid)] & (1u << back)))
        continue;
      crossing[6 * col + back] = crossing[6 * row + d];
      cut[static_cast<std::size_t>(nid)] |= static_cast<std::uint8_t>(1u << back);
    }
  }
  std::vector<Eigen::Triplet<double>> lt, bt, ct;
  lt.reserve(static_cast<std::size_t>(7 * unknowns));
  for (std::int64_t id = 0; id < g.size(); ++id) {
    const std::int64_t row = index[static_cast<std::size_t>(id)];
    if (row < 0) continue;
    lt.emplace_back(int(row), int(row), 6.0);
    for (int d = 0; d < 6; ++d) {
      // Inside points always have their 26 neighbours in range (the grid is padded).
      const std::int64_t col = index[static_cast<std::size_t>(neighbour(id, d))];
      if (cut[static_cast<std::size_t>(id)] & (1u << d)) {
        const Crossing& c = crossing.at(6 * row + d);
        for (int k = 0; k < 3; ++k) ct.emplace_back(int(row), cage.F(c.face, k), c.bary[k]);
      } else if (col >= 0) {
        lt.emplace_back(int(row), int(col), -1.0);
      } else {
        bt.emplace_back(int(row), int(-2 - col), 1.0);
      }
    }
  }
  crossing = {};
  Eigen::SparseMatrix<double> L(unknowns, unknowns), Bc(unknowns, nd), Cr(unknowns, m);
  L.setFromTriplets(lt.begin(), lt.end());
  Bc.setFromTriplets(bt.begin(), bt.end());
  Cr.setFromTriplets(ct.begin(), ct.end());
  lt = {};
  const Eigen::SparseMatrix<double> rhs_all = Bc * D + Cr;  // #unknowns by #cage, sparse

  // Evaluation: each point is the trilinear blend of its cell's corners, where a corner across
  // the cage from the point (or outside it) gives the boundary function where the segment
  // from the point leaves the cage. So W = Ew X + Eb: Ew over the unknowns, Eb the direct part.
  Eigen::SparseMatrix<double, Eigen::RowMajor> Ew(points.rows(), unknowns);
  Eigen::MatrixXd Eb = Eigen::MatrixXd::Zero(points.rows(), m);
  {
    const Eigen::SparseMatrix<double, Eigen::RowMajor> Dr = D;
    std::vector<Eigen::Triplet<double>> et;
    for (Eigen::Index r = 0; r < points.rows(); ++r) {
      const auto& c = cell[static_cast<std::size_t>(r)];
      const Eigen::Vector3d x = points.row(r).transpose();
      const Eigen::Vector3d q =
          (x - g.origin) / g.h - Eigen::Vector3d(double(c[0]), double(c[1]), double(c[2]));
      for (int corner = 0; corner < 8; ++corner) {
        const int di = corner & 1, dj = (corner >> 1) & 1, dk = corner >> 2;
        const double wt =
            (di ? q.x() : 1 - q.x()) * (dj ? q.y() : 1 - q.y()) * (dk ? q.z() : 1 - q.z());
        if (wt == 0) continue;
        const std::int64_t id = g.id(c[0] + di, c[1] + dj, c[2] + dk);
        const std::int64_t idx = index[static_cast<std::size_t>(id)];
        int face = 0;
        Eigen::Vector3d bary;
        if (first_crossing(cage, near.begin(id), near.end(id), x,
                           g.pos(c[0] + di, c[1] + dj, c[2] + dk), &face, &bary)) {
          for (int k = 0; k < 3; ++k) Eb(r, cage.F(face, k)) += wt * bary[k];
        } else if (idx >= 0) {
          et.emplace_back(int(r), int(idx), wt);
        } else {
          for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(Dr, -2 - idx); it;
               ++it)
            Eb(r, it.col()) += wt * it.value();
        }
      }
    }
    Ew.setFromTriplets(et.begin(), et.end());
  }
  rep.assemble_seconds = seconds_since(t0);

  // Direct for small interiors (one factor, cheap back-substitutions), multigrid above: the
  // Cholesky fill of a 3D grid grows like n^2 (docs/performance.md has the crossover).
  const bool multigrid =
      options.solver == HarmonicSolver::kMultigrid ||
      (options.solver == HarmonicSolver::kAuto && unknowns > options.direct_max_unknowns);
  rep.solver = multigrid ? "multigrid" : "direct";
  t0 = Clock::now();
  std::optional<Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower>> direct;
  std::unique_ptr<GridMultigrid> mg;
  if (multigrid) {
    MultigridOptions mo;
    mo.tolerance = options.tolerance;
    mo.threads = options.threads;
    mg = std::make_unique<GridMultigrid>(rep.grid, inside, mo, cut);
    rep.levels = static_cast<int>(mg->stats().level_unknowns.size());
  } else {
    direct.emplace();
    direct->compute(L);
    if (direct->info() != Eigen::Success) {
      throw std::runtime_error("harmonic coordinates: CHOLMOD factorisation failed");
    }
  }
  L = {};
  rep.factor_seconds = seconds_since(t0);

  // Solve in blocks of right-hand sides, interpolating each block straight into the output so
  // the full grid solution (#unknowns by #cage) is never held at once.
  t0 = Clock::now();
  Eigen::MatrixXd W = std::move(Eb);
  auto interpolate = [&](int c0, const Eigen::MatrixXd& X) {
    W.middleCols(c0, X.cols()) += Ew * X;
  };
  if (mg) {
    mg->solve(rhs_all, [&](Eigen::Index c0, const Eigen::MatrixXd& X) {
      interpolate(static_cast<int>(c0), X);
    });
  } else {
    for (int c0 = 0; c0 < m; c0 += options.block) {
      const int nc = std::min(options.block, m - c0);
      interpolate(c0, direct->solve(Eigen::MatrixXd(rhs_all.middleCols(c0, nc))));
    }
  }
  if (mg) {
    rep.iterations = mg->stats().iterations;
    rep.residual = mg->stats().residual;
    // The exact discrete solution is >= 0 (maximum principle); the iteration error leaves
    // weights of about tolerance size on either side of 0 far from a handle, and those are
    // clamped. No renormalisation: the partition-of-unity error stays the solver's own.
    W = W.cwiseMax(0.0);
  }
  rep.solve_seconds = seconds_since(t0);
  rep.total_seconds = seconds_since(t_start);
  log::get("surface")->info(
      "harmonic coordinates: grid {}x{}x{} (h={:.4g}), {} unknowns, {} boundary points, {} "
      "handles, {} solver: classify {:.3f}s, assemble {:.3f}s, factor/setup {:.3f}s, solve "
      "{:.3f}s",
      g.nx, g.ny, g.nz, g.h, unknowns, nd, m, rep.solver, rep.classify_seconds,
      rep.assemble_seconds, rep.factor_seconds, rep.solve_seconds);
  if (mg) {
    log::get("surface")->info(
        "harmonic coordinates: multigrid {} levels, {} iterations, residual {:.2g}", rep.levels,
        rep.iterations, rep.residual);
  }
  if (report) *report = rep;
  return W;
}

namespace {

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= b[i];
      h *= 1099511628211ull;
    }
  }
  template <typename T>
  void value(const T& v) {
    bytes(&v, sizeof v);
  }
};

// v2: stencil edges cut at the cage (the values differ from v1's near the cage).
constexpr char kMagic[8] = {'T', 'S', 'H', 'C', 'v', '2', 0, 0};

}  // namespace

std::string harmonic_cache_key(const TriMesh& cage, const Eigen::MatrixXd& points,
                               const HarmonicOptions& options) {
  Fnv f;
  f.bytes(kMagic, sizeof kMagic);
  for (const Eigen::MatrixXd* M : {&cage.V, &points}) {
    f.value(M->rows());
    f.value(M->cols());
    for (Eigen::Index c = 0; c < M->cols(); ++c) {
      for (Eigen::Index r = 0; r < M->rows(); ++r) f.value((*M)(r, c));
    }
  }
  f.value(cage.F.rows());
  for (Eigen::Index c = 0; c < cage.F.cols(); ++c) {
    for (Eigen::Index r = 0; r < cage.F.rows(); ++r) f.value(cage.F(r, c));
  }
  f.value(options.resolution);
  f.value(options.padding);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(f.h));
  return buf;
}

Eigen::MatrixXd harmonic_coordinates_cached(const TriMesh& cage, const Eigen::MatrixXd& points,
                                            const std::filesystem::path& cache_dir,
                                            const HarmonicOptions& options,
                                            HarmonicReport* report) {
  check_options(options);
  const std::string key = harmonic_cache_key(cage, points, options);
  const auto file = cache_dir / ("hc-" + key + ".bin");
  const auto rows = static_cast<std::uint64_t>(points.rows());
  const auto cols = static_cast<std::uint64_t>(cage.V.rows());
  const std::uint64_t payload = rows * cols * sizeof(double);
  const std::uint64_t header = sizeof kMagic + 3 * sizeof(std::uint64_t);
  std::error_code ec;
  // The expected size is known from the inputs, so a file is only read when it matches it:
  // a corrupt or foreign file cannot make us allocate what it claims.
  if (std::filesystem::is_regular_file(file, ec) &&
      std::filesystem::file_size(file, ec) == header + payload) {
    std::ifstream in(file, std::ios::binary);
    char magic[8];
    std::uint64_t h[3];
    in.read(magic, sizeof magic);
    in.read(reinterpret_cast<char*>(h), sizeof h);
    if (in && std::equal(magic, magic + 8, kMagic) && h[0] == std::stoull(key, nullptr, 16) &&
        h[1] == rows && h[2] == cols) {
      Eigen::MatrixXd W(points.rows(), cage.V.rows());
      in.read(reinterpret_cast<char*>(W.data()), static_cast<std::streamsize>(payload));
      if (in && W.allFinite()) {
        if (report) {
          *report = {};
          report->from_cache = true;
        }
        log::get("surface")->info("harmonic coordinates: loaded {} from the cache", file.string());
        return W;
      }
    }
    log::get("surface")->warn("harmonic coordinates: ignoring unusable cache file {}",
                              file.string());
  }
  Eigen::MatrixXd W = harmonic_coordinates(cage, points, options, report);
  std::filesystem::create_directories(cache_dir, ec);
  // Write then rename, so a crash never leaves a half-written file under the final name.
  const auto tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    const std::uint64_t h[3] = {std::stoull(key, nullptr, 16), rows, cols};
    out.write(kMagic, sizeof kMagic);
    out.write(reinterpret_cast<const char*>(h), sizeof h);
    out.write(reinterpret_cast<const char*>(W.data()), static_cast<std::streamsize>(payload));
    if (!out) {
      log::get("surface")->warn("harmonic coordinates: could not write the cache file {}", tmp);
      std::filesystem::remove(tmp, ec);
      return W;
    }
  }
  std::filesystem::rename(tmp, file, ec);
  if (ec)
    log::get("surface")->warn("harmonic coordinates: could not store {}: {}", file.string(),
                              ec.message());
  return W;
}

}  // namespace toonstage::surface
