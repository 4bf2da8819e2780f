#include "core/motion/marker_set.hpp"

#include <cctype>

#include "core/common/error.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/SVD>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace toonstage::motion {

// Defined in the generated cmu31_marker_set.cpp (config/marker-sets/cmu-31.yaml).
extern const char* const kCmu31MarkerSetYaml;

namespace {

std::size_t line_of(const YAML::Node& n) {
  const auto m = n.Mark();
  return m.line >= 0 ? static_cast<std::size_t>(m.line) + 1 : 0;
}

struct Reader {
  const std::string& file;
  [[noreturn]] void fail(const YAML::Node& n, const std::string& key,
                         const std::string& msg) const {
    throw ConfigError(file, line_of(n), key, msg);
  }
  std::string str(const YAML::Node& parent, const char* k, const std::string& key) const {
    const YAML::Node n = parent[k];
    if (!n) fail(parent, key, "missing");
    if (!n.IsScalar()) fail(n, key, "must be a string");
    return n.as<std::string>();
  }
  double number(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(n, key, "must be a number");
    try {
      const double v = n.as<double>();
      if (!std::isfinite(v)) fail(n, key, "must be finite");
      return v;
    } catch (const YAML::Exception&) {
      fail(n, key, "must be a number, found '" + n.Scalar() + "'");
    }
  }
  void known_keys(const YAML::Node& map, const std::set<std::string>& allowed,
                  const std::string& prefix) const {
    for (const auto& kv : map) {
      const std::string k = kv.first.as<std::string>();
      if (!allowed.count(k)) fail(kv.first, prefix + k, "unknown key");
    }
  }
};

}  // namespace

int MarkerSet::marker_index(const std::string& label) const {
  for (std::size_t i = 0; i < markers.size(); ++i) {
    if (markers[i].label == label) return static_cast<int>(i);
  }
  return -1;
}

std::vector<std::string> MarkerSet::labels() const {
  std::vector<std::string> out;
  for (const auto& m : markers) out.push_back(m.label);
  return out;
}

MarkerSet parse_marker_set(std::string_view yaml, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, e.mark.line >= 0 ? static_cast<std::size_t>(e.mark.line) + 1 : 0, "",
                      e.msg);
  }
  const Reader r{name};
  if (!root.IsMap()) r.fail(root, "", "a marker set is a YAML mapping");
  r.known_keys(root, {"name", "units", "max_gap_frames", "markers", "joints", "hierarchy"}, "");
  MarkerSet set;
  set.name = root["name"] ? r.str(root, "name", "name") : std::string("unnamed");
  if (root["units"]) {
    const std::string u = r.str(root, "units", "units");
    if (u == "m") {
      set.metres_per_unit = 1.0;
    } else if (u == "cm") {
      set.metres_per_unit = 0.01;
    } else if (u == "mm") {
      set.metres_per_unit = 0.001;
    } else {
      r.fail(root["units"], "units", "must be m, cm or mm");
    }
  }
  if (root["max_gap_frames"]) {
    const double g = r.number(root["max_gap_frames"], "max_gap_frames");
    if (g < 0 || g > 100000 || g != std::floor(g)) {
      r.fail(root["max_gap_frames"], "max_gap_frames", "must be an integer in [0, 100000]");
    }
    set.max_gap_frames = static_cast<int>(g);
  }
  const YAML::Node markers = root["markers"];
  if (!markers || !markers.IsSequence() || markers.size() == 0) {
    r.fail(markers ? markers : root, "markers", "must be a non-empty list");
  }
  std::map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < markers.size(); ++i) {
    const YAML::Node m = markers[i];
    const std::string key = "markers[" + std::to_string(i) + "]";
    if (!m.IsMap()) r.fail(m, key, "must be a mapping {label, joint, offset}");
    r.known_keys(m, {"label", "joint", "offset"}, key + ".");
    MarkerDef d;
    d.label = r.str(m, "label", key + ".label");
    d.joint = r.str(m, "joint", key + ".joint");
    if (d.label.empty()) r.fail(m, key + ".label", "must not be empty");
    if (seen.count(d.label)) r.fail(m, key + ".label", "duplicate label '" + d.label + "'");
    seen[d.label] = i;
    const YAML::Node off = m["offset"];
    if (off) {
      if (!off.IsSequence() || off.size() != 3) r.fail(off, key + ".offset", "must be [x, y, z]");
      for (int a = 0; a < 3; ++a) {
        d.offset[a] = r.number(off[static_cast<std::size_t>(a)], key + ".offset");
      }
    }
    set.markers.push_back(std::move(d));
  }
  const YAML::Node joints = root["joints"];
  if (joints) {
    if (!joints.IsSequence()) r.fail(joints, "joints", "must be a list");
    std::set<std::string> joint_names;
    for (std::size_t i = 0; i < joints.size(); ++i) {
      const YAML::Node jn = joints[i];
      const std::string key = "joints[" + std::to_string(i) + "]";
      if (!jn.IsMap()) r.fail(jn, key, "must be a mapping {joint, markers, weights, fit}");
      r.known_keys(jn, {"joint", "markers", "weights", "fit"}, key + ".");
      JointSolveDef d;
      d.joint = r.str(jn, "joint", key + ".joint");
      if (!joint_names.insert(d.joint).second) {
        r.fail(jn, key + ".joint", "joint '" + d.joint + "' listed twice");
      }
      const YAML::Node ms = jn["markers"];
      if (!ms || !ms.IsSequence() || ms.size() == 0) {
        r.fail(ms ? ms : jn, key + ".markers", "must be a non-empty list of labels");
      }
      for (std::size_t k = 0; k < ms.size(); ++k) {
        const std::string label = ms[k].as<std::string>();
        if (!seen.count(label)) {
          r.fail(ms[k], key + ".markers", "unknown marker '" + label + "'");
        }
        d.markers.push_back(label);
      }
      if (const YAML::Node ws = jn["weights"]) {
        if (!ws.IsSequence() || ws.size() != ms.size()) {
          r.fail(ws, key + ".weights", "needs one weight per marker");
        }
        for (std::size_t k = 0; k < ws.size(); ++k) {
          const double w = r.number(ws[k], key + ".weights");
          if (!(w > 0.0)) r.fail(ws[k], key + ".weights", "weights must be positive");
          d.weights.push_back(w);
        }
      } else {
        d.weights.assign(d.markers.size(), 1.0);
      }
      if (const YAML::Node f = jn["fit"]) {
        const std::string fit = f.as<std::string>();
        if (fit == "rigid") {
          d.fit = JointFit::kRigid;
          if (d.markers.size() < 3) r.fail(f, key + ".fit", "a rigid fit needs 3 or more markers");
        } else if (fit != "centroid") {
          r.fail(f, key + ".fit", "must be centroid or rigid");
        }
      }
      set.joints.push_back(std::move(d));
    }
  }
  if (const YAML::Node h = root["hierarchy"]) {
    if (!h.IsSequence()) r.fail(h, "hierarchy", "must be a list of {joint, parent}");
    std::set<std::string> known;
    for (std::size_t i = 0; i < h.size(); ++i) {
      const YAML::Node e = h[i];
      const std::string key = "hierarchy[" + std::to_string(i) + "]";
      if (!e.IsMap()) r.fail(e, key, "must be a mapping {joint, parent}");
      r.known_keys(e, {"joint", "parent", "offset"}, key + ".");
      const std::string joint = r.str(e, "joint", key + ".joint");
      std::string parent;
      if (e["parent"] && !e["parent"].IsNull()) parent = r.str(e, "parent", key + ".parent");
      if (i == 0 && !parent.empty()) r.fail(e, key + ".parent", "the first joint is the root");
      if (i > 0 && !known.count(parent)) {
        r.fail(e, key + ".parent", "parent '" + parent + "' must be listed before its children");
      }
      if (!known.insert(joint).second) r.fail(e, key + ".joint", "joint listed twice");
      set.hierarchy.emplace_back(joint, parent);
      if (const YAML::Node off = e["offset"]) {
        if (!off.IsSequence() || off.size() != 3) r.fail(off, key + ".offset", "must be [x, y, z]");
        if (set.rest_offsets.size() != i) {
          r.fail(off, key + ".offset", "give an offset for every hierarchy joint or for none");
        }
        Eigen::Vector3d v;
        for (int a = 0; a < 3; ++a)
          v[a] = r.number(off[static_cast<std::size_t>(a)], key + ".offset");
        set.rest_offsets.push_back(v);
      } else if (!set.rest_offsets.empty()) {
        r.fail(e, key + ".offset", "give an offset for every hierarchy joint or for none");
      }
    }
  }
  return set;
}

Skeleton skeleton_from_hierarchy(const MarkerSet& set) {
  if (set.hierarchy.empty()) throw Error("marker set '" + set.name + "' has no hierarchy");
  Skeleton s;
  const std::vector<Channel> pos = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
  for (const auto& [joint, parent] : set.hierarchy) {
    s.add_joint(joint, parent.empty() ? -1 : s.find(parent), Eigen::Vector3d::Zero(), pos);
  }
  return s;
}

std::vector<double> hierarchy_frame(const Skeleton& skeleton, const Eigen::MatrixX3d& positions) {
  std::vector<double> frame(static_cast<std::size_t>(skeleton.channel_count()), 0.0);
  for (int j = 0; j < skeleton.size(); ++j) {
    const Joint& jt = skeleton.joint(j);
    Eigen::RowVector3d v = positions.row(j);
    if (jt.parent >= 0) v -= positions.row(jt.parent);
    for (std::size_t c = 0; c < jt.channels.size(); ++c) {
      frame[static_cast<std::size_t>(jt.first_channel) + c] = v[channel_axis(jt.channels[c])];
    }
  }
  return frame;
}

MarkerSet load_marker_set(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open marker set " + path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_marker_set(ss.str(), path.string());
}

MarkerSet cmu31_marker_set() {
  return parse_marker_set(kCmu31MarkerSetYaml, "cmu-31 (built in)");
}

MarkerBinding bind_marker_set(const MarkerSet& set, const Skeleton& skeleton,
                              double metres_per_skeleton_unit) {
  if (!(metres_per_skeleton_unit > 0.0)) throw Error("bind_marker_set: bad unit scale");
  MarkerBinding b;
  b.skeleton = &skeleton;
  b.max_gap_frames = set.max_gap_frames;
  const double scale = set.metres_per_unit / metres_per_skeleton_unit;
  b.set_to_skeleton = scale;
  for (const auto& m : set.markers) {
    const int j = skeleton.find(m.joint);
    if (j < 0) {
      throw Error("marker set '" + set.name + "': marker " + m.label + " is on joint '" + m.joint +
                  "', which the skeleton does not have");
    }
    b.marker_joint.push_back(j);
    b.offsets.push_back(m.offset * scale);
    b.labels.push_back(m.label);
  }
  for (const auto& d : set.joints) {
    const int j = skeleton.find(d.joint);
    if (j < 0) {
      throw Error("marker set '" + set.name + "': joint '" + d.joint + "' is not in the skeleton");
    }
    MarkerBinding::SolveJoint s;
    s.joint = j;
    for (const auto& l : d.markers) s.markers.push_back(set.marker_index(l));
    s.weights = d.weights;
    s.fit = d.fit;
    b.solve.push_back(std::move(s));
  }
  return b;
}

Eigen::MatrixX3d virtual_markers(const MarkerBinding& b, std::span<const double> frame) {
  std::vector<Eigen::Affine3d> global;
  forward_kinematics(*b.skeleton, frame, global);
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(b.marker_joint.size()), 3);
  for (std::size_t m = 0; m < b.marker_joint.size(); ++m) {
    out.row(static_cast<Eigen::Index>(m)) =
        (global[static_cast<std::size_t>(b.marker_joint[m])] * b.offsets[m]).transpose();
  }
  return out;
}

namespace {

// "Subject:LASI " -> "lasi": Vicon Nexus prefixes labels with the subject name, other writers
// pad them with spaces (C3D labels are fixed-width) or change case.
std::string label_key(std::string_view label) {
  if (const auto colon = label.rfind(':'); colon != std::string_view::npos)
    label.remove_prefix(colon + 1);
  while (!label.empty() && (label.back() == ' ' || label.back() == '\0')) label.remove_suffix(1);
  while (!label.empty() && label.front() == ' ') label.remove_prefix(1);
  std::string key(label);
  for (auto& c : key) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return key;
}

}  // namespace

std::vector<int> match_labels(const MarkerSet& set, const std::vector<std::string>& labels) {
  std::vector<int> out;
  out.reserve(labels.size());
  std::vector<std::string> keys;
  for (const auto& m : set.markers) keys.push_back(label_key(m.label));
  std::vector<bool> taken(set.markers.size(), false);
  for (const auto& l : labels) {
    int k = set.marker_index(l);  // exact first
    if (k < 0) {
      const std::string key = label_key(l);
      for (std::size_t i = 0; i < keys.size(); ++i)
        if (!taken[i] && !key.empty() && keys[i] == key) {
          k = static_cast<int>(i);
          break;
        }
    }
    if (k >= 0 && taken[static_cast<std::size_t>(k)]) k = -1;  // one file marker per set marker
    if (k >= 0) taken[static_cast<std::size_t>(k)] = true;
    out.push_back(k);
  }
  return out;
}

MarkerCoverage marker_coverage(const MarkerSet& set, const std::vector<int>& index) {
  MarkerCoverage c;
  std::vector<bool> have(set.markers.size(), false);
  for (const int k : index)
    if (k >= 0 && static_cast<std::size_t>(k) < have.size())
      have[static_cast<std::size_t>(k)] = true;
  for (std::size_t k = 0; k < have.size(); ++k) {
    if (have[k])
      ++c.found;
    else
      c.missing.push_back(set.markers[k].label);
  }
  const std::string root = set.hierarchy.empty() ? std::string() : set.hierarchy.front().first;
  for (const auto& j : set.joints) {
    int n = 0;
    for (const auto& m : j.markers)
      if (const int k = set.marker_index(m); k >= 0 && have[static_cast<std::size_t>(k)]) ++n;
    const bool ok = n >= (j.fit == JointFit::kRigid ? 3 : 1);
    c.solvable += ok ? 1 : 0;
    if (j.joint == root || (root.empty() && &j == &set.joints.front())) c.root = c.root || ok;
  }
  return c;
}

std::string describe_coverage(const MarkerSet& set, const MarkerCoverage& c,
                              std::size_t source_labels) {
  std::string missing;
  for (std::size_t i = 0; i < c.missing.size() && i < 12; ++i)
    missing += (i ? ", " : "") + c.missing[i];
  if (c.missing.size() > 12) missing += ", ...";
  return "the set '" + set.name + "' solves " + std::to_string(c.solvable) + " of its " +
         std::to_string(set.joints.size()) + " joints" + (c.root ? "" : ", not the root,") +
         " from this source: " + std::to_string(c.found) + " of its " +
         std::to_string(set.markers.size()) + " markers are among the source's " +
         std::to_string(source_labels) + " labels (missing: " + missing + ")";
}

const char* to_string(JointState s) {
  switch (s) {
    case JointState::kSolved: return "solved";
    case JointState::kPartial: return "partial";
    case JointState::kHeld: return "held";
    case JointState::kInterpolated: return "interpolated";
    case JointState::kMissing: return "missing";
    case JointState::kUnsolved: return "unsolved";
  }
  return "?";
}

MarkerSolver::MarkerSolver(const MarkerBinding& binding) : b_(binding) {
  reset();
}

void MarkerSolver::reset() {
  rel_.assign(b_.solve.size(), {});
  for (std::size_t i = 0; i < b_.solve.size(); ++i) {
    rel_[i].assign(b_.solve[i].markers.size(), Eigen::Vector3d::Zero());
  }
  last_pos_.assign(b_.solve.size(), Eigen::Vector3d::Zero());
  last_rot_.assign(b_.solve.size(), Eigen::Matrix3d::Identity());
  gap_.assign(b_.solve.size(), 0);
  have_.assign(b_.solve.size(), false);
}

namespace {

// Weighted Kabsch: R, t with R·o + t ≈ x. Returns false when the points are (nearly) collinear.
bool rigid_fit(const std::vector<Eigen::Vector3d>& o, const std::vector<Eigen::Vector3d>& x,
               const std::vector<double>& w, Eigen::Matrix3d& R, Eigen::Vector3d& t) {
  double ws = 0.0;
  Eigen::Vector3d oc = Eigen::Vector3d::Zero();
  Eigen::Vector3d xc = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < o.size(); ++i) {
    ws += w[i];
    oc += w[i] * o[i];
    xc += w[i] * x[i];
  }
  oc /= ws;
  xc /= ws;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double spread = 0.0;
  for (std::size_t i = 0; i < o.size(); ++i) {
    H += w[i] * (o[i] - oc) * (x[i] - xc).transpose();
    spread += w[i] * (o[i] - oc).squaredNorm();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (spread <= 0.0 || sv[1] <= 1e-9 * std::max(sv[0], 1e-300)) return false;
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1.0;
  R = svd.matrixV() * D * svd.matrixU().transpose();
  t = xc - R * oc;
  return true;
}

}  // namespace

void MarkerSolver::solve(const Eigen::MatrixX3d& markers, std::span<const std::uint8_t> valid,
                         JointSolution& out) {
  const int nj = b_.skeleton->size();
  const auto nm = static_cast<Eigen::Index>(b_.marker_joint.size());
  if (markers.rows() != nm || valid.size() != static_cast<std::size_t>(nm)) {
    throw std::invalid_argument("MarkerSolver: marker count does not match the set");
  }
  out.positions.setZero(nj, 3);
  out.rotations.assign(static_cast<std::size_t>(nj), Eigen::Matrix3d::Identity());
  out.state.assign(static_cast<std::size_t>(nj), JointState::kUnsolved);
  std::vector<Eigen::Vector3d>& o = o_;
  std::vector<Eigen::Vector3d>& x = x_;
  std::vector<double>& w = w_;
  for (std::size_t si = 0; si < b_.solve.size(); ++si) {
    const auto& s = b_.solve[si];
    o.clear();
    x.clear();
    w.clear();
    std::vector<std::size_t>& present = present_;  // scratch: no allocation per frame
    present.clear();
    for (std::size_t k = 0; k < s.markers.size(); ++k) {
      const int m = s.markers[k];
      if (!valid[static_cast<std::size_t>(m)] || !markers.row(m).allFinite()) continue;
      present.push_back(k);
      o.push_back(b_.offsets[static_cast<std::size_t>(m)]);
      x.push_back(markers.row(m).transpose());
      w.push_back(s.weights[k]);
    }
    const bool all = present.size() == s.markers.size();
    Eigen::Vector3d p = last_pos_[si];
    Eigen::Matrix3d R = last_rot_[si];
    JointState state = JointState::kHeld;
    if (!present.empty()) {
      bool done = false;
      if (s.fit == JointFit::kRigid && present.size() >= 3) {
        done = rigid_fit(o, x, w, R, p);
      } else if (s.fit == JointFit::kCentroid && all) {
        double ws = 0.0;
        p.setZero();
        for (std::size_t i = 0; i < x.size(); ++i) {
          p += w[i] * x[i];
          ws += w[i];
        }
        p /= ws;
        done = true;
      }
      if (done && all) {
        state = JointState::kSolved;
      } else if (done) {
        state = JointState::kPartial;
      } else if (have_[si]) {
        // Too few markers for the fit: use the ones left with their last known offsets.
        double ws = 0.0;
        p.setZero();
        for (std::size_t i = 0; i < present.size(); ++i) {
          p += w[i] * (x[i] - rel_[si][present[i]]);
          ws += w[i];
        }
        p /= ws;
        state = JointState::kPartial;
      } else {
        state = JointState::kMissing;  // nothing known yet about this joint
      }
    } else if (!have_[si]) {
      state = JointState::kMissing;
    }
    if (state == JointState::kHeld) {
      ++gap_[si];
      if (gap_[si] > b_.max_gap_frames) state = JointState::kMissing;
    } else if (state != JointState::kMissing) {
      gap_[si] = 0;
    }
    if (state == JointState::kSolved || state == JointState::kPartial) {
      // Remember each present marker's offset from the joint for later partial frames.
      for (std::size_t i = 0; i < present.size(); ++i) rel_[si][present[i]] = x[i] - p;
      last_pos_[si] = p;
      last_rot_[si] = R;
      have_[si] = true;
    }
    const auto ju = static_cast<std::size_t>(s.joint);
    out.positions.row(s.joint) = p.transpose();
    out.rotations[ju] = R;
    out.state[ju] = state;
  }
}

std::vector<JointSolution> solve_markers(const MarkerBinding& binding,
                                         const std::vector<Eigen::MatrixX3d>& markers,
                                         const std::vector<std::vector<std::uint8_t>>& valid) {
  if (markers.size() != valid.size()) throw std::invalid_argument("solve_markers: sizes differ");
  MarkerSolver solver(binding);
  std::vector<JointSolution> out(markers.size());
  for (std::size_t t = 0; t < markers.size(); ++t) solver.solve(markers[t], valid[t], out[t]);
  // Bounded gaps between solved frames become linear interpolations.
  const int nj = binding.skeleton->size();
  for (int j = 0; j < nj; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    std::size_t t = 0;
    while (t < out.size()) {
      const JointState s = out[t].state[ju];
      if (s != JointState::kHeld && s != JointState::kMissing) {
        ++t;
        continue;
      }
      const std::size_t start = t;
      while (t < out.size() &&
             (out[t].state[ju] == JointState::kHeld || out[t].state[ju] == JointState::kMissing)) {
        ++t;
      }
      const std::size_t len = t - start;
      if (start == 0 || t >= out.size() || len > static_cast<std::size_t>(binding.max_gap_frames)) {
        continue;
      }
      const Eigen::RowVector3d a = out[start - 1].positions.row(j);
      const Eigen::RowVector3d b = out[t].positions.row(j);
      for (std::size_t k = start; k < t; ++k) {
        const double u = static_cast<double>(k - start + 1) / static_cast<double>(len + 1);
        out[k].positions.row(j) = (1.0 - u) * a + u * b;
        out[k].state[ju] = JointState::kInterpolated;
      }
    }
  }
  return out;
}

}  // namespace toonstage::motion
