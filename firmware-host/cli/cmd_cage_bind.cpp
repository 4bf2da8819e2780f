// toonstage cage-bind MESH CAGE: precompute cage coordinates and report their quality.
//   MESH: a mesh file (OBJ/PLY/glTF/...; --group for one OBJ group) or `performer`.
//   CAGE: a closed triangle mesh file, `auto` (the fitted humanoid cage when MESH is the
//         performer, else a subdivided box) or `box`.
// Prints the cage check (closed, oriented, vertices outside), timings and the property errors:
// partition of unity, linear precision (rest cage reproduces the rest mesh), most negative
// weight, before and after weight reduction.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "core/common/error.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/cage_weights.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mean_value_coordinates.hpp"
#include "core/surface/mesh_io.hpp"
#include "firmware-host/cli/command.hpp"
#include "sim/performer/performer.hpp"

namespace su = toonstage::surface;

namespace {

struct Options {
  std::string mesh, cage, group, coords = "hc", cache, write_cage, solver = "auto";
  int resolution = 64, keep = 16, vertices = 6000, threads = 0;
  double margin = 0.0;
};

void print_errors(const char* what, const su::CoordinateErrors& e) {
  std::printf(
      "%-22s partition of unity %.3g, linear precision %.3g, min weight %.3g, %.1f "
      "weights/vertex\n",
      what, e.partition_of_unity, e.linear_precision, e.min_weight, e.mean_nonzeros);
}

int run(const Options& o) {
  su::TriMesh mesh;
  toonstage::sim::Performer performer;
  const bool is_performer = o.mesh == "performer";
  if (is_performer) {
    toonstage::sim::PerformerOptions po;
    po.target_vertices = o.vertices;
    performer = toonstage::sim::make_performer(po);
    mesh = performer.mesh;
  } else {
    su::MeshReadOptions ro;
    ro.group = o.group;
    mesh = su::read_mesh(o.mesh, ro);
  }
  const auto b = su::bounds(mesh.V);
  const double size = (b.row(1) - b.row(0)).maxCoeff();
  const double margin = o.margin > 0 ? o.margin : 0.02 * size;
  su::TriMesh cage;
  if (o.cage == "auto" && is_performer) {
    su::HumanoidCageOptions co;
    co.margin = margin;
    cage = su::make_humanoid_cage(mesh, performer.skeleton, co);
  } else if (o.cage == "auto" || o.cage == "box") {
    cage = su::make_box_cage(mesh.V, margin, {4, 8, 3});
  } else {
    cage = su::read_mesh(o.cage);
  }
  if (!o.write_cage.empty()) su::write_mesh(o.write_cage, cage);
  std::printf("mesh    %s: %d vertices, %d faces\n", o.mesh.c_str(), mesh.vertex_count(),
              mesh.face_count());
  std::printf("cage    %s: %d handles, %d faces\n", o.cage.c_str(), cage.vertex_count(),
              cage.face_count());
  const auto report = su::check_cage(cage, mesh.V);
  std::printf("check   %s\n", report.summary().c_str());
  if (!report.ok()) {
    throw toonstage::Error(
        "the cage must be a closed, outward-oriented manifold enclosing every "
        "vertex: " +
        report.summary());
  }
  const auto t0 = std::chrono::steady_clock::now();
  Eigen::MatrixXd W;
  if (o.coords == "mvc") {
    W = su::mean_value_coordinates(cage, mesh.V);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("mvc     %.3f s (%.2f us per vertex)\n", s, 1e6 * s / mesh.vertex_count());
  } else {
    su::HarmonicOptions ho;
    ho.resolution = o.resolution;
    ho.solver = o.solver == "direct"      ? su::HarmonicSolver::kDirect
                : o.solver == "multigrid" ? su::HarmonicSolver::kMultigrid
                                          : su::HarmonicSolver::kAuto;
    ho.threads = o.threads;
    su::HarmonicReport hr;
    W = o.cache.empty() ? su::harmonic_coordinates(cage, mesh.V, ho, &hr)
                        : su::harmonic_coordinates_cached(cage, mesh.V, o.cache, ho, &hr);
    if (hr.from_cache) {
      std::printf("hc      loaded from the cache in %s\n", o.cache.c_str());
    } else {
      std::printf("hc      grid %dx%dx%d (spacing %.4g), %d unknowns, %d boundary points\n",
                  hr.grid.x(), hr.grid.y(), hr.grid.z(), hr.spacing, hr.unknowns, hr.dirichlet);
      std::printf("        %s solver", hr.solver);
      if (std::string(hr.solver) == "multigrid") {
        std::printf(": %d levels, %d iterations, residual %.2g", hr.levels, hr.iterations,
                    hr.residual);
      }
      std::printf("\n");
      std::printf(
          "        classify %.3f s, assemble %.3f s, %s %.3f s, solve %.3f s, total %.3f s\n",
          hr.classify_seconds, hr.assemble_seconds,
          std::string(hr.solver) == "multigrid" ? "setup" : "factor", hr.factor_seconds,
          hr.solve_seconds, hr.total_seconds);
    }
  }
  print_errors("full weights", su::coordinate_errors(W, cage, mesh.V));
  const auto reduced = su::reduce_weights(W, o.keep);
  char what[32];
  std::snprintf(what, sizeof what, "kept %d per vertex", o.keep);
  print_errors(what, su::coordinate_errors(reduced, cage, mesh.V));
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "cage-bind", "Bind a cage to a mesh (harmonic or mean value coordinates) and report errors",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("MESH", o->mesh, "mesh file or `performer`")->required();
      sub.add_option("CAGE", o->cage, "cage mesh file, `auto` or `box`")->required();
      sub.add_option("--group", o->group, "OBJ group to keep (e.g. body)");
      sub.add_option("--coords", o->coords, "hc (harmonic) or mvc (mean value)")
          ->check(CLI::IsMember({"hc", "mvc"}));
      sub.add_option("--resolution", o->resolution, "HC grid cells along the longest axis")
          ->check(CLI::Range(8, 256));
      sub.add_option("--solver", o->solver,
                     "HC solver: auto (direct for small interiors, multigrid above), direct "
                     "(CHOLMOD) or multigrid")
          ->check(CLI::IsMember({"auto", "direct", "multigrid"}));
      sub.add_option("--threads", o->threads,
                     "HC multigrid: threads over blocks of handles (0: all hardware threads)")
          ->check(CLI::Range(0, 64));
      sub.add_option("--cache", o->cache, "HC cache folder (hc-<hash>.bin)");
      sub.add_option("--keep", o->keep, "weights kept per vertex for the sparse W")
          ->check(CLI::Range(1, 1000));
      sub.add_option("--margin", o->margin,
                     "generated cage: distance to the mesh (default 2% of its size)");
      sub.add_option("--vertices", o->vertices, "performer: vertex budget")
          ->check(CLI::Range(800, 80000));
      sub.add_option("--write-cage", o->write_cage, "write the cage used (OBJ/PLY)");
      return [o] { return run(*o); };
    });

}  // namespace
