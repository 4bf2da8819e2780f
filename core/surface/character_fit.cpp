#include "core/surface/character_fit.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include "core/common/error.hpp"
#include "core/motion/marker_set.hpp"

namespace toonstage::surface {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string lower_ext(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// The rotation that takes the file's up axis to +Y (a right-handed turn, never a mirror).
Eigen::Matrix3d up_rotation(const std::string& up) {
  Eigen::Matrix3d R;
  if (up == "y") return Eigen::Matrix3d::Identity();
  if (up == "z") {
    R << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // (x, y, z) -> (x, z, -y): Z-up, -Y front -> Y-up, +Z front
  } else if (up == "-z") {
    R << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  } else if (up == "-y") {
    R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  } else if (up == "x") {
    R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  } else if (up == "-x") {
    R << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  } else {
    throw std::invalid_argument("character: up_axis must be auto, y, z, -y, -z, x or -x, not '" +
                                up + "'");
  }
  return R;
}

// The turn about +Y that takes the facing direction to +Z.
Eigen::Matrix3d facing_rotation(const std::string& facing) {
  double deg = 0;
  if (facing == "+z" || facing == "z") {
    deg = 0;
  } else if (facing == "-z") {
    deg = 180;
  } else if (facing == "+x" || facing == "x") {
    deg = -90;
  } else if (facing == "-x") {
    deg = 90;
  } else {
    throw std::invalid_argument("character: facing must be auto, +z, -z, +x or -x, not '" + facing +
                                "'");
  }
  return Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

// A humanoid is tallest along its up axis; in a T-pose the arm span is about the height, so Y
// stays unless Z is clearly longer.
std::string auto_up(const Eigen::MatrixXd& V) {
  const auto b = bounds(V);
  const Eigen::RowVector3d ext = b.row(1) - b.row(0);
  if (ext.z() > 1.2 * ext.y() && ext.z() >= 0.8 * ext.x()) return "z";
  return "y";
}

// Feet point forward: the soles' centroid lies in front of the shins'. Upright (Y up) mesh.
std::string auto_facing(const Eigen::MatrixXd& V) {
  const auto b = bounds(V);
  const double y0 = b(0, 1), h = b(1, 1) - b(0, 1);
  Eigen::Vector2d sole = Eigen::Vector2d::Zero(), shin = Eigen::Vector2d::Zero();
  int ns = 0, nh = 0;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const double y = V(i, 1) - y0;
    const Eigen::Vector2d xz(V(i, 0), V(i, 2));
    if (y < 0.03 * h) {
      sole += xz;
      ++ns;
    } else if (y > 0.10 * h && y < 0.20 * h) {
      shin += xz;
      ++nh;
    }
  }
  if (ns == 0 || nh == 0) return "+z";
  const Eigen::Vector2d d = sole / ns - shin / nh;
  if (d.norm() < 1e-3 * h) return "+z";  // no clear feet: the glTF convention
  if (std::abs(d.x()) > std::abs(d.y())) return d.x() > 0 ? "+x" : "-x";
  return d.y() > 0 ? "+z" : "-z";
}

void transform_mesh(TriMesh& m, const Eigen::Matrix3d& R, double s, const Eigen::Vector3d& t) {
  m.V = ((s * R) * m.V.transpose()).colwise() + t;
  m.V.transposeInPlace();
  if (m.N.rows() == m.V.rows()) {
    m.N = (R * m.N.transpose()).transpose();
  } else {
    m.N = vertex_normals(m.V, m.F);
  }
}

// The skeleton with new rest positions (same names, parents, channels, end sites).
motion::Skeleton with_rest(const motion::Skeleton& s, const Eigen::MatrixX3d& P) {
  motion::Skeleton out;
  for (int j = 0; j < s.size(); ++j) {
    const auto& joint = s.joint(j);
    const Eigen::Vector3d offset =
        joint.parent < 0 ? Eigen::Vector3d(P.row(j).transpose())
                         : Eigen::Vector3d((P.row(j) - P.row(joint.parent)).transpose());
    out.add_joint(joint.name, joint.parent, offset, joint.channels, joint.is_end_site);
  }
  return out;
}

std::vector<int> subtree(const motion::Skeleton& s, int root) {
  std::vector<int> out{root};
  for (std::size_t k = 0; k < out.size(); ++k) {
    for (int c : s.joint(out[k]).children) out.push_back(c);
  }
  return out;
}

std::vector<int> path_from_root(const motion::Skeleton& s, int j) {
  std::vector<int> p;
  for (; j >= 0; j = s.joint(j).parent) p.push_back(j);
  std::reverse(p.begin(), p.end());
  return p;
}

// Turns and scales the subtree of `pivot` about P(pivot) so that its point `from` lands on `to`:
// by the shortest turn (an arm: the hand may be forward of the shoulder), or with `frontal` only
// about +Z, in the (x, y) plane (a leg: the toes keep pointing forward).
void swing_chain(const motion::Skeleton& s, Eigen::MatrixX3d& P, int pivot,
                 const Eigen::Vector3d& from, const Eigen::Vector3d& to, double min_ratio,
                 double max_ratio, bool frontal) {
  const Eigen::Vector3d c = P.row(pivot).transpose();
  Eigen::Vector3d a = from - c, b = to - c;
  if (frontal) {
    a.z() = 0;
    b.z() = 0;
  }
  if (a.norm() < 1e-6 || b.norm() < 1e-6) return;
  const double ratio = std::clamp(b.norm() / a.norm(), min_ratio, max_ratio);
  const Eigen::Matrix3d R = Eigen::Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
  for (int j : subtree(s, pivot)) {
    const Eigen::Vector3d p = P.row(j).transpose();
    P.row(j) = (c + ratio * (R * (p - c))).transpose();
  }
}

// A standing person's height from the rest pose: skeletons end at the head joint (CMU's is at the
// chin), well below the top of the head, while the hip joint is at about 0.53 of the height
// (anthropometric tables), so the larger of the two estimates is used.
double stature(const Eigen::MatrixX3d& P) {
  const double bottom = P.col(1).minCoeff();
  return std::max(P.col(1).maxCoeff() - bottom, (P(0, 1) - bottom) / 0.53);
}

// The upper body (the root's children that rise above it) stretched vertically about the root
// so that the top joint sits a head's half-height below the top of the mesh.
void fit_upper_body(const motion::Skeleton& s, Eigen::MatrixX3d& P, const TriMesh& mesh) {
  const auto b = bounds(mesh.V);
  const double H = b(1, 1) - b(0, 1);
  const double root_y = P(0, 1);
  const double top = P.col(1).maxCoeff();
  if (!(top - root_y > 0.1 * H)) return;
  const double f = std::clamp((b(1, 1) - 0.09 * H - root_y) / (top - root_y), 0.8, 1.5);
  for (int c : s.joint(0).children) {
    const std::vector<int> sub = subtree(s, c);
    double high = -1e300;
    for (int j : sub) high = std::max(high, P(j, 1));
    if (high < root_y + 0.1 * H) continue;  // a leg
    for (int j : sub) P(j, 1) = root_y + f * (P(j, 1) - root_y);
    // The spine (the joints near the middle) into the middle of the torso front to back; the
    // joints above follow.
    const double root_x = P(0, 0);
    for (int j : sub) {
      if (std::abs(P(j, 0) - root_x) > 0.03 * H) continue;
      double z = 0;
      int n = 0;
      for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
        if (std::abs(mesh.V(i, 1) - P(j, 1)) < 0.01 * H &&
            std::abs(mesh.V(i, 0) - root_x) < 0.1 * H) {
          z += mesh.V(i, 2);
          ++n;
        }
      }
      if (n < 8) continue;
      const double dz = z / n - P(j, 2);
      for (int c2 : subtree(s, j)) P(c2, 2) += dz;
    }
  }
}

// Moves each joint below `pivot` (elbow, wrist, knee, ankle, ...) across its bone into the
// middle of the limb around it: the centroid of the mesh's cross-section (the ring of vertices
// in a thin slab across the bone, on the limb's side, nearest the joint). The subtree moves
// along, so a bent A-pose arm is followed segment by segment.
void centre_chain(const motion::Skeleton& s, Eigen::MatrixX3d& P, int pivot, const TriMesh& mesh,
                  int side, double root_x, double H) {
  const std::vector<int> chain = subtree(s, pivot);
  for (std::size_t k = 1; k < chain.size(); ++k) {
    const int j = chain[k], parent = s.joint(j).parent;
    Eigen::Vector3d d = (P.row(j) - P.row(parent)).transpose();
    if (d.norm() < 0.02 * H) continue;  // a joint at its parent's place (finger bases, thumbs)
    d.normalize();
    const Eigen::Vector3d p = P.row(j).transpose();
    std::vector<Eigen::Index> slab;
    Eigen::Index nearest = -1;
    double best = 1e300;
    for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
      const Eigen::Vector3d v = mesh.V.row(i).transpose();
      if (side * (v.x() - root_x) <= 0) continue;
      const Eigen::Vector3d r = v - p;
      if (std::abs(r.dot(d)) > 0.012 * H || r.norm() > 0.08 * H) continue;
      slab.push_back(i);
      if (r.norm() < best) {
        best = r.norm();
        nearest = i;
      }
    }
    if (slab.size() < 8) continue;
    // The ring the nearest vertex is on: a limb is at most ~0.07 H across (a knee).
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    int n = 0;
    for (const Eigen::Index i : slab) {
      if ((mesh.V.row(i) - mesh.V.row(nearest)).norm() > 0.07 * H) continue;
      centre += mesh.V.row(i).transpose();
      ++n;
    }
    if (n < 8) continue;
    Eigen::Vector3d delta = centre / n - p;
    delta -= delta.dot(d) * d;  // across the bone only: the fit set the lengths
    for (const int c : subtree(s, j)) P.row(c) += delta.transpose();
  }
}

// The pose skeleton's arms and legs onto the mesh's (both upright, facing +Z, same height).
Eigen::MatrixX3d fit_limbs(const motion::Skeleton& s, Eigen::MatrixX3d P, const TriMesh& mesh) {
  fit_upper_body(s, P, mesh);
  const auto b = bounds(mesh.V);
  const double H = b(1, 1) - b(0, 1);
  const Eigen::Vector3d root = P.row(0).transpose();
  auto lateral = [&](const Eigen::Vector3d& p, int side) { return side * (p.x() - root.x()); };
  // The first joint on the way out whose lateral distance exceeds `threshold`: the shoulder or
  // hip the limb swings about (the clavicle and hip joints start at the spine).
  auto pivot_of = [&](int end, int side, double threshold) {
    for (int j : path_from_root(s, end)) {
      if (lateral(P.row(j).transpose(), side) > threshold) return j;
    }
    return -1;
  };
  for (int side : {1, -1}) {
    // Arm: its most lateral joint (a T-pose's finger ends) to the mesh's most lateral point
    // above the hips (an A-pose's finger tips).
    int hand = -1;
    for (int j = 0; j < s.size(); ++j) {
      if (hand < 0 || lateral(P.row(j).transpose(), side) > lateral(P.row(hand).transpose(), side))
        hand = j;
    }
    int arm_pivot = hand >= 0 ? pivot_of(hand, side, 0.05 * H) : -1;
    if (arm_pivot >= 0 && arm_pivot != hand) {
      Eigen::Index best = -1;
      for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
        if (mesh.V(i, 1) < root.y() - 0.15 * H) continue;
        if (best < 0 || side * mesh.V(i, 0) > side * mesh.V(best, 0)) best = i;
      }
      if (best >= 0 && lateral(mesh.V.row(best).transpose(), side) > 0.1 * H) {
        swing_chain(s, P, arm_pivot, P.row(hand).transpose(), mesh.V.row(best).transpose(), 0.7,
                    1.4, false);
        centre_chain(s, P, arm_pivot, mesh, side, root.x(), H);
      }
    }
    // Leg: its lowest joint to the centre of the mesh's sole on that side.
    int foot = -1;
    for (int j = 0; j < s.size(); ++j) {
      if (lateral(P.row(j).transpose(), side) < 0.01 * H) continue;
      if (foot < 0 || P(j, 1) < P(foot, 1)) foot = j;
    }
    if (foot < 0) continue;
    const int leg_pivot = pivot_of(foot, side, 0.02 * H);
    if (leg_pivot < 0 || leg_pivot == foot) continue;
    Eigen::Vector3d sole = Eigen::Vector3d::Zero();
    int n = 0;
    for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
      if (mesh.V(i, 1) < b(0, 1) + 0.05 * H && lateral(mesh.V.row(i).transpose(), side) > 0) {
        sole += mesh.V.row(i).transpose();
        ++n;
      }
    }
    if (n == 0) continue;
    sole /= n;
    sole.y() = std::max(sole.y(), P(foot, 1));  // the joint stays as high above the sole
    swing_chain(s, P, leg_pivot, P.row(foot).transpose(), sole, 0.8, 1.25, true);
    centre_chain(s, P, leg_pivot, mesh, side, root.x(), H);
  }
  return P;
}

void fnv(std::uint64_t& h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
}

}  // namespace

std::string heat_weights_key(const TriMesh& mesh, const motion::Skeleton& rig,
                             const HeatWeightOptions& options) {
  std::uint64_t h = 14695981039346656037ull;
  const std::string tag = "toonstage heat weights v1";
  fnv(h, tag.data(), tag.size());
  const Eigen::Index dims[2] = {mesh.V.rows(), mesh.F.rows()};
  fnv(h, dims, sizeof dims);
  fnv(h, mesh.V.data(), static_cast<std::size_t>(mesh.V.size()) * sizeof(double));
  fnv(h, mesh.F.data(), static_cast<std::size_t>(mesh.F.size()) * sizeof(int));
  const Eigen::MatrixX3d P = motion::rest_positions(rig);
  fnv(h, P.data(), static_cast<std::size_t>(P.size()) * sizeof(double));
  for (const auto& j : rig.joints()) fnv(h, &j.parent, sizeof j.parent);
  fnv(h, &options.heat, sizeof options.heat);
  fnv(h, &options.max_influences, sizeof options.max_influences);
  fnv(h, &options.min_weight, sizeof options.min_weight);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

SkinWeights heat_weights_cached(const TriMesh& mesh, const motion::Skeleton& rig,
                                const HeatWeightOptions& options,
                                const std::filesystem::path& cache_dir, bool* from_cache) {
  if (from_cache) *from_cache = false;
  const std::filesystem::path file =
      cache_dir / ("heat-" + heat_weights_key(mesh, rig, options) + ".bin");
  const std::int64_t rows = mesh.vertex_count(), cols = rig.size();
  // File: magic, rows, cols, nnz, then nnz (row int32, col int32, weight double).
  {
    std::ifstream in(file, std::ios::binary);
    std::int64_t head[4] = {};
    if (in && in.read(reinterpret_cast<char*>(head), sizeof head) && head[0] == 0x5457484b31 &&
        head[1] == rows && head[2] == cols && head[3] >= 0 && head[3] <= rows * 16) {
      std::vector<Eigen::Triplet<double>> t;
      t.reserve(static_cast<std::size_t>(head[3]));
      bool ok = true;
      for (std::int64_t k = 0; k < head[3] && ok; ++k) {
        std::int32_t rc[2];
        double w;
        ok = static_cast<bool>(in.read(reinterpret_cast<char*>(rc), sizeof rc)) &&
             static_cast<bool>(in.read(reinterpret_cast<char*>(&w), sizeof w)) && rc[0] >= 0 &&
             rc[0] < rows && rc[1] >= 0 && rc[1] < cols && std::isfinite(w);
        if (ok) t.emplace_back(rc[0], rc[1], w);
      }
      if (ok) {
        SkinWeights W(rows, cols);
        W.setFromTriplets(t.begin(), t.end());
        try {
          validate_weights(W, static_cast<int>(rows), static_cast<int>(cols), 1e-6);
          if (from_cache) *from_cache = true;
          return W;
        } catch (const std::invalid_argument&) {
          // a damaged file: recompute below
        }
      }
    }
  }
  SkinWeights W = heat_weights(mesh, rig, options);
  std::error_code ec;
  std::filesystem::create_directories(cache_dir, ec);
  // Written aside and renamed, so a reader never sees half a file.
  const std::filesystem::path part = file.string() + ".part";
  {
    std::ofstream out(part, std::ios::binary);
    const std::int64_t head[4] = {0x5457484b31, rows, cols, W.nonZeros()};
    out.write(reinterpret_cast<const char*>(head), sizeof head);
    for (int i = 0; i < W.outerSize(); ++i) {
      for (SkinWeights::InnerIterator it(W, i); it; ++it) {
        const std::int32_t rc[2] = {i, static_cast<std::int32_t>(it.col())};
        const double w = it.value();
        out.write(reinterpret_cast<const char*>(rc), sizeof rc);
        out.write(reinterpret_cast<const char*>(&w), sizeof w);
      }
    }
    if (!out) {
      std::filesystem::remove(part, ec);
      return W;  // a cache that cannot be written costs only the next start's time
    }
  }
  std::filesystem::rename(part, file, ec);
  if (ec) std::filesystem::remove(part, ec);
  return W;
}

double guess_metres_per_unit(const motion::Skeleton& skeleton) {
  const Eigen::MatrixX3d rest = motion::rest_positions(skeleton);
  if (rest.rows() == 0) return 1.0;
  const double extent = (rest.colwise().maxCoeff() - rest.colwise().minCoeff()).maxCoeff();
  return extent > 5.0 ? motion::kCmuMetresPerUnit : 1.0;
}

motion::MotionClip clip_on_character(const motion::MotionClip& clip, const motion::Skeleton& rig,
                                     const JointMap& map, const RetargetOptions& options,
                                     RetargetReport* report, JointBinding* binding,
                                     const std::string& rig_source) {
  std::vector<std::string> names;
  for (const auto& j : clip.skeleton.joints()) names.push_back(j.name);
  const JointBinding b = bind_joints(map, names, rig, rig_source);
  motion::MotionClip renamed = clip;
  rename_to_rig(renamed.skeleton, b);
  if (binding) *binding = b;
  return retarget(renamed, rig, options, report);
}

TriMesh to_fitted_frame(TriMesh mesh, const FittedCharacter& fit) {
  transform_mesh(mesh, fit.rotation, fit.scale, fit.translation);
  return mesh;
}

FittedCharacter fit_character(const std::filesystem::path& file, const motion::Skeleton& pose,
                              double metres_per_unit, const CharacterFitOptions& o,
                              const FitProgress& progress) {
  if (!(o.scale >= 0) || !std::isfinite(o.scale))
    throw std::invalid_argument("character: scale must be >= 0 (0: automatic)");
  if (!(metres_per_unit > 0)) throw std::invalid_argument("character: metres_per_unit must be > 0");
  if (pose.size() < 2) throw std::invalid_argument("character: the pose skeleton has no bone");
  auto report = [&](double f, const std::string& what) {
    if (progress) progress(f, what);
  };
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) throw Error("character: no such file " + name);
  FittedCharacter out;
  auto t0 = Clock::now();
  report(0.0, "reading " + name);
  const std::string ext = lower_ext(file);
  Character& c = out.character;
  if (ext == ".obj" || ext == ".ply") {
    MeshReadOptions ro;
    ro.group = o.group;
    c.mesh = read_mesh(file, ro);
  } else {
    if (!o.group.empty())
      throw ParseError(name, "character.group applies to OBJ files only (this is " + ext + ")");
    c = read_character(file);
  }
  if (c.mesh.face_count() == 0) throw ParseError(name, "the mesh has no triangles");
  if (!c.mesh.V.allFinite()) throw ParseError(name, "the mesh has non-finite vertex positions");
  const bool rigged = c.skeleton.size() > 1 && c.has_skin();
  out.skin_from_file = rigged;
  out.read_seconds = since(t0);
  t0 = Clock::now();
  report(0.1, "fitting");

  // Upright and facing +Z.
  out.up_axis = o.up_axis == "auto" ? auto_up(c.mesh.V) : o.up_axis;
  Eigen::Matrix3d R = up_rotation(out.up_axis);
  Eigen::MatrixXd upright = (R * c.mesh.V.transpose()).transpose();
  out.facing = o.facing != "auto" ? o.facing : rigged ? "+z" : auto_facing(upright);
  R = facing_rotation(out.facing) * R;
  upright = (R * c.mesh.V.transpose()).transpose();
  // Scale to the pose skeleton's height, feet on its lowest joint, centred under its root.
  const Eigen::MatrixX3d pose_rest = motion::rest_positions(pose) * metres_per_unit;
  const double pose_height = stature(pose_rest);
  const auto ub = bounds(upright);
  const double mesh_height = ub(1, 1) - ub(0, 1);
  if (!(mesh_height > 0)) throw ParseError(name, "the mesh is flat (no height once upright)");
  double s = o.scale;
  if (s == 0) {
    if (!(pose_height > 0))
      throw std::invalid_argument("character: the pose skeleton's rest pose has no height");
    s = pose_height / mesh_height;
  }
  out.scale = s;
  // Horizontally the middle of the body at the root's height (the pelvis), not of the bounds:
  // feet and hands reach forward.
  Eigen::Vector3d centre(0.5 * (ub(0, 0) + ub(1, 0)), ub(0, 1), 0.5 * (ub(0, 2) + ub(1, 2)));
  {
    const double root_frac =
        pose_height > 0 ? (pose_rest(0, 1) - pose_rest.col(1).minCoeff()) / pose_height : 0.5;
    const double y = ub(0, 1) + root_frac * mesh_height;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0;
    for (Eigen::Index i = 0; i < upright.rows(); ++i) {
      if (std::abs(upright(i, 1) - y) > 0.03 * mesh_height) continue;
      sum += Eigen::Vector2d(upright(i, 0), upright(i, 2));
      ++n;
    }
    if (n >= 8 && !rigged) {
      centre.x() = sum.x() / n;
      centre.z() = sum.y() / n;
    }
  }
  const Eigen::Vector3d target(pose_rest(0, 0), pose_rest.col(1).minCoeff(), pose_rest(0, 2));
  const Eigen::Vector3d t = target - s * centre;
  transform_mesh(c.mesh, R, s, t);
  out.rotation = R;
  out.translation = t;

  if (rigged) {
    const Eigen::MatrixX3d P = motion::rest_positions(c.skeleton);
    Eigen::MatrixX3d Q = ((s * R) * P.transpose()).transpose();
    Q.rowwise() += t.transpose();
    c.skeleton = with_rest(c.skeleton, Q);
    out.fit_seconds = since(t0);
    report(1.0, "ready (the file's skin)");
    return out;
  }
  // A bare mesh: the pose skeleton, its limbs onto the mesh's, bound with heat weights.
  c.skeleton = with_rest(pose, fit_limbs(pose, pose_rest, c.mesh));
  out.fit_seconds = since(t0);
  t0 = Clock::now();
  report(0.2, "heat weights for " + std::to_string(c.mesh.vertex_count()) + " vertices");
  try {
    c.weights = o.cache_dir.empty() ? heat_weights(c.mesh, c.skeleton, o.heat)
                                    : heat_weights_cached(c.mesh, c.skeleton, o.heat, o.cache_dir,
                                                          &out.weights_from_cache);
  } catch (const std::invalid_argument& e) {
    throw ParseError(name, std::string("cannot bind the mesh: ") + e.what());
  }
  out.bind_seconds = since(t0);
  report(1.0, out.weights_from_cache ? "ready (heat weights from the cache)" : "ready");
  return out;
}

}  // namespace toonstage::surface
