#include "core/stretch/stretch_clip.hpp"

#include "core/common/error.hpp"
#include "core/filter/motion_filter.hpp"
#include "core/motion/bvh.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

namespace toonstage::stretch {

namespace {

std::size_t line_of(const YAML::Node& n) {
  return n.Mark().line >= 0 ? static_cast<std::size_t>(n.Mark().line) + 1 : 0;
}

double number(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n.IsScalar()) throw ConfigError(file, line_of(n), key, "must be a number");
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) throw ConfigError(file, line_of(n), key, "must be finite");
    return v;
  } catch (const YAML::Exception&) {
    throw ConfigError(file, line_of(n), key, "must be a number, found '" + n.Scalar() + "'");
  }
}

}  // namespace

std::vector<JointEdit> parse_edits(std::string_view yaml, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, e.mark.line >= 0 ? static_cast<std::size_t>(e.mark.line) + 1 : 0, "",
                      e.msg);
  }
  if (!root.IsMap() || !root["edits"]) {
    throw ConfigError(name, line_of(root), "edits", "an edits file has a top-level 'edits' list");
  }
  for (const auto& kv : root) {
    if (kv.first.as<std::string>() != "edits") {
      throw ConfigError(name, line_of(kv.first), kv.first.as<std::string>(), "unknown key");
    }
  }
  const YAML::Node list = root["edits"];
  if (!list.IsSequence()) throw ConfigError(name, line_of(list), "edits", "must be a list");
  std::vector<JointEdit> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node e = list[i];
    const std::string key = "edits[" + std::to_string(i) + "]";
    if (!e.IsMap()) throw ConfigError(name, line_of(e), key, "must be a mapping");
    JointEdit d;
    d.file = name;
    d.line = line_of(e);
    for (const auto& kv : e) {
      const std::string k = kv.first.as<std::string>();
      if (k != "joint" && k != "frames" && k != "offset" && k != "target" && k != "weight") {
        throw ConfigError(name, line_of(kv.first), key + "." + k, "unknown key");
      }
    }
    if (!e["joint"] || !e["joint"].IsScalar()) {
      throw ConfigError(name, line_of(e), key + ".joint", "missing");
    }
    d.joint = e["joint"].as<std::string>();
    if (const YAML::Node f = e["frames"]) {
      if (!f.IsSequence() || f.size() != 2) {
        throw ConfigError(name, line_of(f), key + ".frames", "must be [first, last]");
      }
      const double a = number(f[0], name, key + ".frames");
      const double b = number(f[1], name, key + ".frames");
      if (a < 0 || b < a || a != std::floor(a) || b != std::floor(b) || b > 1e9) {
        throw ConfigError(name, line_of(f), key + ".frames", "must be integers 0 <= first <= last");
      }
      d.first_frame = static_cast<int>(a);
      d.last_frame = static_cast<int>(b);
    }
    const bool has_offset = static_cast<bool>(e["offset"]);
    const bool has_target = static_cast<bool>(e["target"]);
    if (has_offset == has_target) {
      throw ConfigError(name, line_of(e), key, "needs exactly one of 'offset' or 'target'");
    }
    const YAML::Node v = has_offset ? e["offset"] : e["target"];
    const std::string vk = key + (has_offset ? ".offset" : ".target");
    if (!v.IsSequence() || v.size() != 3)
      throw ConfigError(name, line_of(v), vk, "must be [x, y, z]");
    for (int a = 0; a < 3; ++a) d.value[a] = number(v[static_cast<std::size_t>(a)], name, vk);
    d.absolute = has_target;
    if (const YAML::Node w = e["weight"]) {
      d.weight = number(w, name, key + ".weight");
      if (!(d.weight > 0.0) || d.weight > 1e9) {
        throw ConfigError(name, line_of(w), key + ".weight", "must be in (0, 1e9]");
      }
    }
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<JointEdit> load_edits(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open edits file " + path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_edits(ss.str(), path.string());
}

std::vector<int> end_effectors(const motion::Skeleton& s) {
  std::vector<int> out;
  for (int j = 0; j < s.size(); ++j) {
    if (s.joint(j).is_end_site) continue;
    bool leaf = true;
    for (int c : s.joint(j).children) leaf = leaf && s.joint(c).is_end_site;
    if (leaf) out.push_back(j);
  }
  return out;
}

namespace {

std::vector<int> resolve(const motion::Skeleton& s, const std::vector<std::string>& names,
                         const char* what) {
  if (names.empty()) return end_effectors(s);
  std::vector<int> out;
  for (const auto& n : names) {
    const int j = s.find(n);
    if (j < 0) throw Error(std::string(what) + ": no joint '" + n + "' in the skeleton");
    out.push_back(j);
  }
  return out;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const auto k =
      static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

StretchResult stretch_positions(const motion::Skeleton& skeleton, double rate_hz,
                                std::vector<Eigen::MatrixX3d> original,
                                std::vector<Eigen::MatrixX3d> filtered,
                                const StretchParams& params) {
  if (original.size() != filtered.size()) throw Error("stretch: pose sequences differ in length");
  const int n = skeleton.size();
  const auto frames = static_cast<int>(original.size());
  StretchResult r;
  r.stats.frames = frames;
  SolverOptions so;
  so.fix_root = params.fix_root;
  StretchSolver solver(skeleton, so);

  // Effector targets: the original effector trajectories through the cartoon filter.
  const std::vector<int> eff = params.effectors.enabled
                                   ? resolve(skeleton, params.effectors.joints, "effectors")
                                   : std::vector<int>{};
  Eigen::MatrixXd eff_filtered;
  if (!eff.empty() && frames > 0) {
    Eigen::MatrixXd traj(frames, 3 * static_cast<int>(eff.size()));
    for (int t = 0; t < frames; ++t) {
      for (std::size_t k = 0; k < eff.size(); ++k) {
        traj.block<1, 3>(t, 3 * static_cast<int>(k)) =
            original[static_cast<std::size_t>(t)].row(eff[k]);
      }
    }
    eff_filtered = filter::cartoon_filter(traj, rate_hz, params.filter);
  }
  const std::vector<int> elong = params.elongation.enabled
                                     ? resolve(skeleton, params.elongation.joints, "elongation")
                                     : std::vector<int>{};
  for (int j : elong) {
    if (skeleton.joint(j).parent < 0) throw Error("elongation: the root has no bone");
  }
  struct EditRef {
    int joint;
    const JointEdit* edit;
  };
  std::vector<EditRef> edits;
  for (const auto& e : params.edits) {
    const int j = skeleton.find(e.joint);
    if (j < 0) {
      throw ConfigError(e.file, e.line, "joint", "no joint '" + e.joint + "' in the skeleton");
    }
    edits.push_back({j, &e});
  }

  std::set<ConstraintSet> sets;
  std::vector<double> times;
  times.reserve(original.size());
  double res_sum = 0.0;
  std::int64_t res_count = 0;
  r.stretched.resize(original.size());
  // Per frame: accumulate Σw·q and Σw per joint, then one constraint per joint touched.
  std::vector<Eigen::Vector3d> wq(static_cast<std::size_t>(n));
  std::vector<double> ws(static_cast<std::size_t>(n));
  ConstraintSet set;
  Eigen::MatrixX3d targets;
  for (int t = 0; t < frames; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    const auto start = std::chrono::steady_clock::now();
    const Eigen::MatrixX3d& pf = filtered[tu];
    std::fill(wq.begin(), wq.end(), Eigen::Vector3d::Zero());
    std::fill(ws.begin(), ws.end(), 0.0);
    auto add = [&](int j, const Eigen::Vector3d& q, double w) {
      wq[static_cast<std::size_t>(j)] += w * q;
      ws[static_cast<std::size_t>(j)] += w;
    };
    for (std::size_t k = 0; k < eff.size(); ++k) {
      add(eff[k], eff_filtered.block<1, 3>(t, 3 * static_cast<int>(k)).transpose(),
          params.effectors.weight);
    }
    for (int j : elong) {
      const int p = skeleton.joint(j).parent;
      const Eigen::Vector3d bone = (pf.row(j) - pf.row(p)).transpose();
      const double len = bone.norm();
      if (len < 1e-12) continue;
      const int a = std::max(0, t - 1);
      const int b = std::min(frames - 1, t + 1);
      const double speed = b > a ? (filtered[static_cast<std::size_t>(b)].row(j) -
                                    filtered[static_cast<std::size_t>(a)].row(j))
                                           .norm() *
                                       rate_hz / (b - a)
                                 : 0.0;
      const double e = std::min(params.elongation.gain * speed / len, params.elongation.clamp);
      add(j, pf.row(p).transpose() + (1.0 + e) * bone, params.elongation.weight);
    }
    for (const auto& er : edits) {
      const JointEdit& e = *er.edit;
      if (t < e.first_frame || (e.last_frame >= 0 && t > e.last_frame)) continue;
      add(er.joint, e.absolute ? e.value : Eigen::Vector3d(pf.row(er.joint).transpose() + e.value),
          e.weight);
    }
    set.joints.clear();
    set.weights.clear();
    for (int j = 0; j < n; ++j) {
      if (ws[static_cast<std::size_t>(j)] > 0.0) {
        set.joints.push_back(j);
        set.weights.push_back(ws[static_cast<std::size_t>(j)]);
      }
    }
    targets.resize(static_cast<Eigen::Index>(set.joints.size()), 3);
    for (std::size_t i = 0; i < set.joints.size(); ++i) {
      const auto ju = static_cast<std::size_t>(set.joints[i]);
      targets.row(static_cast<Eigen::Index>(i)) = (wq[ju] / ws[ju]).transpose();
    }
    SolveStatus st = solver.set_constraints(set);
    if (st.ok()) st = solver.solve(pf, targets, r.stretched[tu]);
    if (!st.ok()) throw Error("stretch: frame " + std::to_string(t) + ": " + st.message);
    times.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
            .count());
    sets.insert(set);
    for (std::size_t i = 0; i < set.joints.size(); ++i) {
      const double d =
          (targets.row(static_cast<Eigen::Index>(i)) - r.stretched[tu].row(set.joints[i])).norm();
      res_sum += d * d;
      ++res_count;
      r.stats.residual_max = std::max(r.stats.residual_max, d);
    }
  }
  temporal_smooth(r.stretched, params.smooth_iterations);

  // Statistics.
  std::vector<double> ratios;
  const auto bones = skeleton.bones();
  for (int t = 0; t < frames; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    for (const auto& [a, b] : bones) {
      const double l0 = (original[tu].row(a) - original[tu].row(b)).norm();
      if (l0 < 1e-9) continue;
      ratios.push_back((r.stretched[tu].row(a) - r.stretched[tu].row(b)).norm() / l0);
    }
    r.stats.root_drift_max =
        std::max(r.stats.root_drift_max, (r.stretched[tu].row(0) - original[tu].row(0)).norm());
  }
  if (!ratios.empty()) {
    r.stats.bone_ratio_min = *std::min_element(ratios.begin(), ratios.end());
    r.stats.bone_ratio_max = *std::max_element(ratios.begin(), ratios.end());
    r.stats.bone_ratio_median = percentile(ratios, 0.5);
  }
  r.stats.residual_rms = res_count ? std::sqrt(res_sum / static_cast<double>(res_count)) : 0.0;
  r.stats.factorisations = solver.factorisations();
  r.stats.constraint_sets = static_cast<int>(sets.size());
  r.stats.solve_us_median = percentile(times, 0.5);
  r.stats.solve_us_p99 = percentile(times, 0.99);
  r.original = std::move(original);
  r.filtered = std::move(filtered);
  return r;
}

StretchResult stretch_clip(const motion::MotionClip& clip, const StretchParams& params,
                           motion::MotionClip* filtered_clip) {
  motion::MotionClip f = filter::filter_motion(clip, params.filter);
  std::vector<Eigen::MatrixX3d> original;
  std::vector<Eigen::MatrixX3d> filtered;
  for (int t = 0; t < clip.frame_count(); ++t) {
    original.push_back(motion::joint_positions(clip.skeleton, clip.frame(t)));
    filtered.push_back(motion::joint_positions(f.skeleton, f.frame(t)));
  }
  StretchResult r = stretch_positions(clip.skeleton, clip.rate(), std::move(original),
                                      std::move(filtered), params);
  if (filtered_clip) *filtered_clip = std::move(f);
  return r;
}

motion::MotionClip stretched_bvh(const motion::MotionClip& filtered_clip, const StretchResult& r) {
  motion::MotionClip out;
  out.skeleton = motion::stretchable_skeleton(filtered_clip.skeleton);
  out.frame_time = filtered_clip.frame_time;
  out.channels.resize(filtered_clip.frame_count(), out.skeleton.channel_count());
  std::vector<double> frame(static_cast<std::size_t>(out.skeleton.channel_count()));
  for (int t = 0; t < filtered_clip.frame_count(); ++t) {
    motion::stretched_frame(filtered_clip.skeleton, filtered_clip.frame(t), out.skeleton,
                            r.stretched[static_cast<std::size_t>(t)], frame);
    for (std::size_t c = 0; c < frame.size(); ++c)
      out.channels(t, static_cast<Eigen::Index>(c)) = frame[c];
  }
  return out;
}

namespace {

double metres_per_unit(const std::string& units) {
  if (units == "mm") return 0.001;
  if (units == "cm") return 0.01;
  if (units == "m") return 1.0;
  throw Error("unsupported C3D POINT:UNITS '" + units + "' (mm, cm or m)");
}

}  // namespace

MarkerStretch stretch_markers(const motion::C3dFile& c, const motion::MarkerSet& set,
                              const StretchParams& params) {
  if (c.frame_count() == 0) throw Error("stretch: the C3D file has no frames");
  if (!(c.rate > 0.0)) throw Error("stretch: the C3D file has no frame rate");
  filter::validate(params.filter, c.rate);
  MarkerStretch out;
  out.rate = c.rate;
  out.skeleton = motion::skeleton_from_hierarchy(set);
  const motion::MarkerBinding b =
      motion::bind_marker_set(set, out.skeleton, metres_per_unit(c.units));
  const std::vector<int> index = motion::match_labels(set, c.labels);
  for (int i : index) out.matched_labels += i >= 0;
  if (out.matched_labels == 0) {
    throw Error("stretch: none of the file's marker labels is in marker set '" + set.name + "'");
  }
  const auto frames = static_cast<std::size_t>(c.frame_count());
  std::vector<Eigen::MatrixX3d> markers(frames);
  std::vector<std::vector<std::uint8_t>> valid(frames);
  for (std::size_t t = 0; t < frames; ++t) {
    markers[t].setZero(static_cast<Eigen::Index>(set.markers.size()), 3);
    valid[t].assign(set.markers.size(), 0);
    for (int k = 0; k < c.point_count(); ++k) {
      const int i = index[static_cast<std::size_t>(k)];
      if (i < 0) continue;
      markers[t].row(i) = c.point(static_cast<int>(t), k).transpose();
      valid[t][static_cast<std::size_t>(i)] = c.valid(static_cast<int>(t), k);
    }
  }
  const auto sol = motion::solve_markers(b, markers, valid);
  const int nj = out.skeleton.size();
  std::vector<Eigen::MatrixX3d> original;
  Eigen::MatrixXd traj(c.frame_count(), 3 * nj);
  for (std::size_t t = 0; t < frames; ++t) {
    for (auto st : sol[t].state) {
      out.held_joint_frames += st == motion::JointState::kHeld ||
                               st == motion::JointState::kMissing ||
                               st == motion::JointState::kUnsolved;
    }
    original.push_back(sol[t].positions);
    for (int j = 0; j < nj; ++j) {
      traj.block<1, 3>(static_cast<Eigen::Index>(t), 3 * j) = sol[t].positions.row(j);
    }
  }
  const Eigen::MatrixXd ftraj = filter::cartoon_filter(traj, c.rate, params.filter);
  std::vector<Eigen::MatrixX3d> filtered(frames, Eigen::MatrixX3d(nj, 3));
  for (std::size_t t = 0; t < frames; ++t) {
    for (int j = 0; j < nj; ++j) {
      filtered[t].row(j) = ftraj.block<1, 3>(static_cast<Eigen::Index>(t), 3 * j);
    }
  }
  out.result =
      stretch_positions(out.skeleton, c.rate, std::move(original), std::move(filtered), params);
  return out;
}

motion::MotionClip positions_bvh(const motion::Skeleton& skeleton,
                                 const std::vector<Eigen::MatrixX3d>& positions, double rate_hz) {
  motion::MotionClip out;
  out.skeleton = skeleton;
  out.frame_time = 1.0 / rate_hz;
  out.channels.resize(static_cast<Eigen::Index>(positions.size()), skeleton.channel_count());
  for (std::size_t t = 0; t < positions.size(); ++t) {
    const auto f = motion::hierarchy_frame(skeleton, positions[t]);
    for (std::size_t k = 0; k < f.size(); ++k) {
      out.channels(static_cast<Eigen::Index>(t), static_cast<Eigen::Index>(k)) = f[k];
    }
  }
  return out;
}

}  // namespace toonstage::stretch
