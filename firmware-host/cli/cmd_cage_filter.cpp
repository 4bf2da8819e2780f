// toonstage cage-filter MESHSEQ CAGE -o OUTDIR: the paper's cage-based squash-and-stretch
// (§4.1) on a dense mesh sequence (a folder of OBJ/PLY frames with one connectivity).
//   CAGE: a cage file, or `box` (a subdivided box around the bind mesh). `auto` is the same box
//         here: a mesh sequence carries no skeleton, so the humanoid cage that `cage-bind
//         performer auto` fits is not available; pass it as a file (skin --write-cage).
// The sequence's frame rate: --rate, else MESHSEQ/sequence.json (written by `toonstage skin`);
// with neither the command refuses to guess.
// Binds the cage to --bind (the template's rest pose; default the first frame) (harmonic or mean
// value coordinates, reduced to --keep per vertex), then per frame: handle fit, streaming LoG on
// the handle trajectories, rebuild
// (--variant detail: v + W(c~ - c), the default; paper: W c~), optional cosine in-betweens.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <string>

#include "core/common/error.hpp"
#include "core/surface/cage.hpp"
#include "core/surface/cage_filter.hpp"
#include "core/surface/harmonic_coordinates.hpp"
#include "core/surface/mean_value_coordinates.hpp"
#include "core/surface/mesh_io.hpp"
#include "firmware-host/cli/command.hpp"

namespace su = toonstage::surface;

namespace {

struct Options {
  std::string seq, cage, output, variant = "detail", coords = "hc", cache, format = "ply", bind;
  double sigma = 0.05, amplitude = 1.0, rate = 0.0, regularisation = 1e-6;  // rate 0: unset
  int resolution = 64, keep = 16, inbetween = 0;
};

// The sequence's rate: --rate, else sequence.json's rate_hz; `from` says which.
double sequence_rate(const Options& o, std::string* from) {
  const auto meta_file = std::filesystem::path(o.seq) / "sequence.json";
  double meta_rate = 0.0;
  if (std::filesystem::exists(meta_file)) {
    std::ifstream in(meta_file);
    const auto j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("rate_hz") || !j["rate_hz"].is_number() ||
        !(j["rate_hz"].get<double>() > 0))
      throw toonstage::Error(meta_file.string() + ": no positive rate_hz in it");
    meta_rate = j["rate_hz"].get<double>();
  }
  if (o.rate > 0) {
    *from = meta_rate > 0 && std::abs(meta_rate - o.rate) > 1e-9 * meta_rate
                ? "--rate (sequence.json says " + std::to_string(meta_rate) + " Hz)"
                : "--rate";
    return o.rate;
  }
  if (meta_rate > 0) {
    *from = "sequence.json";
    return meta_rate;
  }
  throw toonstage::Error("the sequence's frame rate is unknown: " + o.seq +
                         " has no sequence.json (toonstage skin writes one); pass --rate HZ");
}

int run(const Options& o) {
  std::string rate_from;
  const double rate = sequence_rate(o, &rate_from);
  su::MeshSequenceReader seq(o.seq);
  su::TriMesh first = seq.read(0);
  // The bind mesh: the pose the cage was made for (a template's rest pose), else frame 0.
  const su::TriMesh bind = o.bind.empty() ? first : su::read_mesh(o.bind);
  if (bind.V.rows() != first.V.rows() || bind.F != first.F) {
    throw toonstage::Error(o.bind + ": the bind mesh's vertices/faces differ from the sequence's");
  }
  su::TriMesh cage;
  if (o.cage == "box" || o.cage == "auto") {
    const auto b = su::bounds(bind.V);
    cage = su::make_box_cage(bind.V, 0.02 * (b.row(1) - b.row(0)).maxCoeff(), {4, 8, 3});
  } else {
    cage = su::read_mesh(o.cage);
  }
  const auto check = su::check_cage(cage, bind.V);
  if (!check.ok()) {
    throw toonstage::Error("the cage does not enclose the bind mesh" +
                           std::string(o.bind.empty() ? " (frame 0; see --bind)" : "") + ": " +
                           check.summary());
  }
  Eigen::MatrixXd dense;
  if (o.coords == "mvc") {
    dense = su::mean_value_coordinates(cage, bind.V);
  } else {
    su::HarmonicOptions ho;
    ho.resolution = o.resolution;
    dense = o.cache.empty() ? su::harmonic_coordinates(cage, bind.V, ho)
                            : su::harmonic_coordinates_cached(cage, bind.V, o.cache, ho);
  }
  const su::CageWeights W = su::reduce_weights(dense, o.keep);
  su::CageFilterParams p;
  p.filter.sigma_s = o.sigma;
  p.filter.amplitude = o.amplitude;
  p.variant = su::parse_cage_filter_variant(o.variant);
  p.regularisation = o.regularisation;
  su::CageFilter filter(W, cage.V, rate, p);
  std::printf("sequence  %s: %d frames, %d vertices; cage %d handles (%s, %d kept per vertex)\n",
              o.seq.c_str(), seq.frame_count(), first.vertex_count(), cage.vertex_count(),
              o.coords.c_str(), o.keep);
  std::printf(
      "filter    sigma %.3g s, amplitude %.3g at %.4g Hz (%s): lookahead %d frames; variant %s\n",
      o.sigma, o.amplitude, rate, rate_from.c_str(), filter.lookahead_frames(),
      su::to_string(p.variant));
  su::MeshSequenceWriter writer(o.output, "." + o.format);
  su::TriMesh out = first;
  Eigen::MatrixXd prev_V, prev_c, blend_c;
  bool have_prev = false;
  double residual_sum = 0, seconds = 0;
  auto write = [&] {
    // Cosine in-betweens from the previous output frame (cage-based for the paper's rebuild).
    if (have_prev && o.inbetween > 0) {
      su::TriMesh mid = out;
      for (int i = 1; i <= o.inbetween; ++i) {
        const double alpha = std::numbers::pi / 2 * i / (o.inbetween + 1);
        if (p.variant == su::CageFilterVariant::kPaper) {
          su::cosine_interpolate(prev_c, filter.filtered_handles(), alpha, blend_c);
          su::rebuild(W, blend_c, mid.V);
        } else {
          const double c = std::cos(alpha), s = std::sin(alpha);
          mid.V = c * c * prev_V + s * s * out.V;
        }
        mid.N = su::vertex_normals(mid.V, mid.F);
        writer.write(mid);
      }
    }
    prev_V = out.V;
    prev_c = filter.filtered_handles();
    have_prev = true;
    out.N = su::vertex_normals(out.V, out.F);
    writer.write(out);
  };
  for (int t = 0; t < seq.frame_count(); ++t) {
    const su::TriMesh frame = t == 0 ? first : seq.read(t);
    const auto t0 = std::chrono::steady_clock::now();
    const bool ready = filter.push(frame.V, out.V);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    residual_sum += filter.last_residual();
    if (ready) write();
  }
  while (filter.drain(out.V)) write();
  std::printf("fit       mean RMS residual %.4g (model units)\n", residual_sum / seq.frame_count());
  std::printf("per frame %.1f us (fit + filter + rebuild)\n", 1e6 * seconds / seq.frame_count());
  std::printf("wrote     %d frames to %s\n", writer.frames_written(), o.output.c_str());
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "cage-filter", "Cartoon-filter a mesh sequence through a cage (paper §4.1)",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("MESHSEQ", o->seq, "folder of OBJ/PLY frames with one connectivity")
          ->required()
          ->check(CLI::ExistingDirectory);
      sub.add_option("CAGE", o->cage,
                     "cage mesh file, or `box` (= `auto` here: a box around the bind mesh; "
                     "cage-bind's humanoid `auto` needs the skeleton, pass its cage file)")
          ->required();
      sub.add_option("-o,--output", o->output, "output folder")->required();
      sub.add_option("--bind", o->bind,
                     "mesh the cage was made for (same connectivity; default: frame 0)");
      sub.add_option("--sigma", o->sigma, "LoG sigma, seconds")
          ->capture_default_str()
          ->check(CLI::Range(0.001, 2.0));
      sub.add_option("--amplitude", o->amplitude, "LoG amplitude")
          ->capture_default_str()
          ->check(CLI::Range(-10.0, 10.0));
      sub.add_option("--variant", o->variant, "detail (v + W(c~-c)) or paper (W c~)")
          ->capture_default_str()
          ->check(CLI::IsMember({"detail", "paper"}));
      sub.add_option("--rate", o->rate,
                     "frame rate of the sequence, Hz (default: MESHSEQ/sequence.json's, as "
                     "toonstage skin writes it; required without one)")
          ->check(CLI::Range(1.0, 1000.0));
      sub.add_option("--coords", o->coords, "hc (harmonic) or mvc (mean value)")
          ->capture_default_str()
          ->check(CLI::IsMember({"hc", "mvc"}));
      sub.add_option("--resolution", o->resolution, "HC grid cells along the longest axis")
          ->capture_default_str()
          ->check(CLI::Range(8, 256));
      sub.add_option("--cache", o->cache, "HC cache folder (default: none, computed each run)");
      sub.add_option("--keep", o->keep, "weights kept per vertex")
          ->capture_default_str()
          ->check(CLI::Range(1, 1000));
      sub.add_option("--regularisation", o->regularisation, "fit pull toward the previous frame")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 1.0));
      sub.add_option("--inbetween", o->inbetween, "cosine in-betweens per frame (up-sampling)")
          ->capture_default_str()
          ->check(CLI::Range(0, 16));
      sub.add_option("--format", o->format, "ply or obj")
          ->capture_default_str()
          ->check(CLI::IsMember({"ply", "obj"}));
      return [o] { return run(*o); };
    });

}  // namespace
