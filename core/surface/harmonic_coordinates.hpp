#pragma once
// Harmonic coordinates (Joshi, Meyer, DeRose, Green and Sanocki 2007, "Harmonic coordinates for
// character articulation"): for every cage vertex j, the solution h_j of Laplace's equation
// inside the cage with boundary values that are the piecewise-linear hat function of j on the
// cage faces. Discretised on a regular voxel grid over the cage's bounds:
//  - grid points inside the cage (ray winding along x) are the unknowns;
//  - a stencil edge from an unknown that crosses the cage is cut: its far end counts as a
//    boundary value, the hat functions at the crossing (the crossed face's barycentrics), even
//    when the far end is inside another part of the cage, so parts closer than a cell (two
//    legs) do not share values; an outside neighbour with no crossing found (tangent edges) takes
//    the hat functions at its closest cage point;
//  - the 7-point Laplacian over the unknowns is solved for all #cage right-hand sides either by
//    a direct factorisation (CHOLMOD supernodal Cholesky, fill-reducing ordering), for small
//    interiors, or by multigrid-preconditioned CG (grid_multigrid.hpp), whose cost grows
//    linearly with the interior where the factor's fill grows like its square;
//  - weights at the points are the trilinear interpolation of their cell's corners, a corner
//    across the cage from the point giving the hat functions where the segment leaves the cage.
// Properties: partition of unity to solver precision (the multigrid's tolerance), non-negativity
// (discrete maximum principle; the multigrid clamps its iteration error at 0), linear precision
// and boundary interpolation up to the grid error, first order in the spacing:
// docs/performance.md gives measured figures.
#include "core/surface/mesh.hpp"

#include <Eigen/Core>

#include <filesystem>
#include <optional>

namespace toonstage::surface {

enum class HarmonicSolver {
  kAuto,       // direct up to direct_max_unknowns interior points, multigrid above
  kDirect,     // CHOLMOD: exact, but time and memory grow like the square of the interior
  kMultigrid,  // CG with a multigrid V-cycle: linear in the interior, to `tolerance`
};

struct HarmonicOptions {
  int resolution = 64;  // grid cells along the cage's longest axis; range [8, 256]
  int padding = 2;      // extra cells around the cage's bounds; range [1, 8]
  int block = 32;       // direct: right-hand sides solved together (memory vs BLAS-3 speed)
  HarmonicSolver solver = HarmonicSolver::kAuto;
  // kAuto's crossover. Up to the multigrid's coarsest level (4000) the multigrid would itself
  // be one direct solve, and CHOLMOD's is exact in about as little time; above it the multigrid
  // is faster on every cage measured (docs/performance.md), in CPU time: 1.4x at 9k unknowns
  // (humanoid cage, 64 cells), 25x at 262k (box cage, 64 cells).
  int direct_max_unknowns = 4000;
  double tolerance = 1e-8;  // multigrid: relative residual per handle
  int threads = 0;          // multigrid: threads over blocks of handles (0: all hardware threads)
};

struct HarmonicReport {
  Eigen::Vector3i grid = Eigen::Vector3i::Zero();  // grid points per axis
  double spacing = 0;                              // grid spacing, model units
  int unknowns = 0;                                // interior grid points
  int dirichlet = 0;                               // boundary grid points
  double classify_seconds = 0, assemble_seconds = 0, factor_seconds = 0, solve_seconds = 0;
  double total_seconds = 0;  // factor_seconds: the multigrid's setup for that solver
  bool from_cache = false;
  const char* solver = "";  // "direct" or "multigrid"
  int levels = 0;           // multigrid: grids in the hierarchy
  int iterations = 0;       // multigrid: CG iterations of the slowest block of handles
  double residual = 0;      // multigrid: largest relative residual reached
};

// #points by #cage vertices. The cage must be closed and enclose the points. Throws
// std::invalid_argument for bad options or an empty interior.
Eigen::MatrixXd harmonic_coordinates(const TriMesh& cage, const Eigen::MatrixXd& points,
                                     const HarmonicOptions& options = {},
                                     HarmonicReport* report = nullptr);

// The key of a harmonic-coordinates computation: a 64-bit FNV-1a hash of the cage (V, F), the
// points and the options, as 16 hex digits. The solver is not part of it: both give the same
// coordinates to the multigrid's tolerance.
std::string harmonic_cache_key(const TriMesh& cage, const Eigen::MatrixXd& points,
                               const HarmonicOptions& options);

// As harmonic_coordinates(), but first looks in `cache_dir` for "hc-<key>.bin" and stores the
// result there after computing it (the directory is created; a corrupt or mismatched file is
// ignored and rewritten), so a daemon restart does not recompute the weights.
Eigen::MatrixXd harmonic_coordinates_cached(const TriMesh& cage, const Eigen::MatrixXd& points,
                                            const std::filesystem::path& cache_dir,
                                            const HarmonicOptions& options = {},
                                            HarmonicReport* report = nullptr);

}  // namespace toonstage::surface
