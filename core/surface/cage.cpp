#include "core/surface/cage.hpp"

#include "core/common/log.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <queue>
#include <sstream>
#include <stdexcept>

namespace toonstage::surface {
namespace {

using Eigen::Vector3d;

Vector3d row3(const Eigen::MatrixXd& M, Eigen::Index i) {
  return M.row(i).transpose();
}

double signed_volume(const TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.face_count(); ++f) {
    v += row3(m.V, m.F(f, 0)).dot(row3(m.V, m.F(f, 1)).cross(row3(m.V, m.F(f, 2)))) / 6.0;
  }
  return v;
}

}  // namespace

double winding_number(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Vector3d& p) {
  // Van Oosterom & Strackee's solid angle of each triangle seen from p.
  double total = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Vector3d a = row3(V, F(f, 0)) - p, b = row3(V, F(f, 1)) - p, c = row3(V, F(f, 2)) - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    total += 2.0 * std::atan2(num, den);
  }
  return total / (4.0 * std::numbers::pi);
}

Vector3d closest_point_on_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                   const Vector3d& c, Vector3d* bary) {
  // Ericson, Real-Time Collision Detection §5.1.5: Voronoi regions of the triangle.
  auto out = [&](double u, double v, double w) {
    if (bary) *bary = Vector3d(u, v, w);
    return Vector3d(u * a + v * b + w * c);
  };
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return out(1, 0, 0);
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return out(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return out(1 - v, v, 0);
  }
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return out(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return out(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return out(0, 1 - w, w);
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return out(1 - v - w, v, w);
}

double surface_distance(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Vector3d& p,
                        int* face) {
  double best = 1e300;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Vector3d q =
        closest_point_on_triangle(p, row3(V, F(f, 0)), row3(V, F(f, 1)), row3(V, F(f, 2)));
    const double d = (q - p).squaredNorm();
    if (d < best) {
      best = d;
      if (face) *face = static_cast<int>(f);
    }
  }
  return std::sqrt(best);
}

std::string CageReport::summary() const {
  std::ostringstream s;
  s << (boundary_edges == 0 && nonmanifold_edges == 0 ? "closed manifold" : "NOT a closed manifold")
    << " (" << boundary_edges << " boundary, " << nonmanifold_edges << " non-manifold edges), "
    << "volume " << volume << ", " << outside.size() << " points outside";
  if (!outside.empty()) {
    s << " (first:";
    for (std::size_t i = 0; i < std::min<std::size_t>(outside.size(), 10); ++i) {
      s << ' ' << outside[i];
    }
    s << (outside.size() > 10 ? " ...)" : ")");
  }
  return s.str();
}

CageReport check_cage(const TriMesh& cage, const Eigen::MatrixXd& points, double clearance) {
  CageReport r;
  std::map<std::pair<int, int>, int> directed;
  for (int f = 0; f < cage.face_count(); ++f) {
    for (int k = 0; k < 3; ++k) ++directed[{cage.F(f, k), cage.F(f, (k + 1) % 3)}];
  }
  for (const auto& [e, n] : directed) {
    if (n > 1) ++r.nonmanifold_edges;
    const auto twin = directed.find({e.second, e.first});
    if (twin == directed.end())
      ++r.boundary_edges;
    else if (twin->second != 1 && e.first < e.second)
      ++r.nonmanifold_edges;
  }
  r.volume = signed_volume(cage);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Vector3d p = row3(points, i);
    const bool inside = winding_number(cage.V, cage.F, p) > 0.5;
    if (!inside || (clearance > 0 && surface_distance(cage.V, cage.F, p) < clearance)) {
      r.outside.push_back(static_cast<int>(i));
    }
  }
  return r;
}

void orient_outward(TriMesh& cage) {
  const int nf = cage.face_count();
  std::map<std::pair<int, int>, std::vector<int>> edge_faces;
  for (int f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = cage.F(f, k), b = cage.F(f, (k + 1) % 3);
      edge_faces[{std::min(a, b), std::max(a, b)}].push_back(f);
    }
  }
  for (const auto& [e, faces] : edge_faces) {
    if (faces.size() != 2) {
      throw std::invalid_argument("cage is not a closed manifold at edge " +
                                  std::to_string(e.first) + "-" + std::to_string(e.second));
    }
  }
  auto has_directed = [&](int f, int a, int b) {
    for (int k = 0; k < 3; ++k) {
      if (cage.F(f, k) == a && cage.F(f, (k + 1) % 3) == b) return true;
    }
    return false;
  };
  std::vector<char> done(static_cast<std::size_t>(nf), 0);
  for (int seed = 0; seed < nf; ++seed) {
    if (done[static_cast<std::size_t>(seed)]) continue;
    std::queue<int> q;
    q.push(seed);
    done[static_cast<std::size_t>(seed)] = 1;
    while (!q.empty()) {
      const int f = q.front();
      q.pop();
      for (int k = 0; k < 3; ++k) {
        const int a = cage.F(f, k), b = cage.F(f, (k + 1) % 3);
        for (int g : edge_faces[{std::min(a, b), std::max(a, b)}]) {
          if (g == f || done[static_cast<std::size_t>(g)]) continue;
          // A consistent neighbour walks the shared edge the other way.
          if (has_directed(g, a, b)) std::swap(cage.F(g, 1), cage.F(g, 2));
          done[static_cast<std::size_t>(g)] = 1;
          q.push(g);
        }
      }
    }
  }
  if (signed_volume(cage) < 0) cage.F.col(1).swap(cage.F.col(2));
}

TriMesh make_box_cage(const Eigen::MatrixXd& V, double margin, const Eigen::Vector3i& div) {
  if (V.rows() == 0) throw std::invalid_argument("make_box_cage: no points");
  if ((div.array() < 1).any()) throw std::invalid_argument("make_box_cage: divisions < 1");
  const Vector3d lo = V.colwise().minCoeff().transpose() - Vector3d::Constant(margin);
  const Vector3d hi = V.colwise().maxCoeff().transpose() + Vector3d::Constant(margin);
  // Lattice points on the box surface, numbered on first use.
  std::map<std::array<int, 3>, int> id;
  std::vector<Vector3d> pts;
  auto vid = [&](int i, int j, int k) {
    const std::array<int, 3> key = {i, j, k};
    auto it = id.find(key);
    if (it != id.end()) return it->second;
    const Vector3d t(double(i) / div.x(), double(j) / div.y(), double(k) / div.z());
    pts.push_back(lo + (hi - lo).cwiseProduct(t));
    id.emplace(key, static_cast<int>(pts.size()) - 1);
    return static_cast<int>(pts.size()) - 1;
  };
  std::vector<Eigen::Vector3i> tris;
  auto quad = [&](int a, int b, int c, int d) {
    tris.emplace_back(a, b, c);
    tris.emplace_back(a, c, d);
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, w = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      for (int a = 0; a < div[u]; ++a) {
        for (int b = 0; b < div[w]; ++b) {
          std::array<int, 4> corner;
          for (int c = 0; c < 4; ++c) {
            std::array<int, 3> ijk{};
            ijk[static_cast<std::size_t>(axis)] = side * div[axis];
            ijk[static_cast<std::size_t>(u)] = a + ((c == 1 || c == 2) ? 1 : 0);
            ijk[static_cast<std::size_t>(w)] = b + ((c >= 2) ? 1 : 0);
            corner[static_cast<std::size_t>(c)] = vid(ijk[0], ijk[1], ijk[2]);
          }
          quad(corner[0], corner[1], corner[2], corner[3]);
        }
      }
    }
  }
  TriMesh cage;
  cage.V.resize(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) cage.V.row(static_cast<Eigen::Index>(i)) = pts[i];
  cage.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t i = 0; i < tris.size(); ++i) {
    cage.F.row(static_cast<Eigen::Index>(i)) = tris[i].transpose();
  }
  orient_outward(cage);
  return cage;
}

int inflate_to_enclose(TriMesh& cage, const Eigen::MatrixXd& points, double clearance,
                       int max_iterations) {
  for (int pass = 0; pass < max_iterations; ++pass) {
    Eigen::VectorXd need_at = Eigen::VectorXd::Zero(cage.V.rows());
    Eigen::MatrixXd dir = Eigen::MatrixXd::Zero(cage.V.rows(), 3);
    int bad = 0;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      const Vector3d p = row3(points, i);
      int face = -1;
      const double d = surface_distance(cage.V, cage.F, p, &face);
      const bool inside = winding_number(cage.V, cage.F, p) > 0.5;
      if (inside && d >= clearance) continue;
      ++bad;
      // Move the nearest face out along its normal past the point (a little more than needed,
      // so that it converges in few passes).
      const double need = (inside ? clearance - d : clearance + d) * 1.25 + 1e-9;
      const Vector3d a = row3(cage.V, cage.F(face, 0)), b = row3(cage.V, cage.F(face, 1)),
                     c = row3(cage.V, cage.F(face, 2));
      const Vector3d n = (b - a).cross(c - a).normalized();
      for (int k = 0; k < 3; ++k) {
        const int v = cage.F(face, k);
        if (need > need_at(v)) {
          need_at(v) = need;
          dir.row(v) = n.transpose();
        }
      }
    }
    log::get("surface")->debug("cage inflation pass {}: {} points outside or too close", pass, bad);
    if (bad == 0) return pass;
    for (Eigen::Index v = 0; v < cage.V.rows(); ++v) cage.V.row(v) += need_at(v) * dir.row(v);
  }
  return check_cage(cage, points, clearance).outside.empty() ? max_iterations : -1;
}

namespace {

// Box modelling for the humanoid cage: rings of 4 corners extruded from quads of a torso.
struct Ring {
  Vector3d c, u, w;
  double umin = 0, umax = 0, wmin = 0, wmax = 0;
  Vector3d corner(double su, double sw) const {
    return c + (su > 0 ? umax : umin) * u + (sw > 0 ? wmax : wmin) * w;
  }
};

struct Builder {
  std::vector<Vector3d> v;
  std::vector<std::array<int, 4>> quads;
  int add(const Vector3d& p) {
    v.push_back(p);
    return static_cast<int>(v.size()) - 1;
  }
  // Extrudes the quad `root` (4 vertex ids, cyclic) through `rings`, capping the end.
  void extrude(std::array<int, 4> root, const std::vector<Ring>& rings) {
    for (const Ring& r : rings) {
      Vector3d centre = Vector3d::Zero();
      for (int k : root) centre += v[static_cast<std::size_t>(k)] / 4.0;
      std::array<int, 4> next{};
      for (std::size_t k = 0; k < 4; ++k) {
        const Vector3d d = v[static_cast<std::size_t>(root[k])] - centre;
        next[k] = add(r.corner(d.dot(r.u), d.dot(r.w)));
      }
      for (std::size_t k = 0; k < 4; ++k) {
        quads.push_back({root[k], root[(k + 1) % 4], next[(k + 1) % 4], next[k]});
      }
      root = next;
    }
    quads.push_back(root);
  }
};

// Distance from p to segment [a, b].
double segment_distance(const Vector3d& p, const Vector3d& a, const Vector3d& b) {
  const Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

}  // namespace

TriMesh make_humanoid_cage(const TriMesh& mesh, const motion::Skeleton& skeleton,
                           const HumanoidCageOptions& options) {
  auto J = [&](const char* name) {
    const int j = skeleton.find(name);
    if (j < 0) {
      throw std::invalid_argument(std::string("humanoid cage: the skeleton has no joint '") + name +
                                  "' (CMU joint names expected)");
    }
    return j;
  };
  const Eigen::MatrixX3d P = motion::rest_positions(skeleton);
  auto pos = [&](const char* name) { return Vector3d(P.row(J(name)).transpose()); };
  // Body chains, by the joint owning each bone.
  enum Chain { kTorso, kHead, kLArm, kRArm, kLLeg, kRLeg, kLFoot, kRFoot, kNone };
  std::vector<int> chain(static_cast<std::size_t>(skeleton.size()), kNone);
  auto assign = [&](Chain c, std::initializer_list<const char*> names) {
    for (const char* n : names) {
      const int j = skeleton.find(n);
      if (j >= 0) chain[static_cast<std::size_t>(j)] = c;
    }
  };
  assign(kTorso, {"Hips", "LowerBack", "Spine", "Spine1", "LHipJoint", "RHipJoint", "LeftShoulder",
                  "RightShoulder"});
  assign(kHead, {"Neck", "Neck1", "Head"});
  assign(kLArm,
         {"LeftArm", "LeftForeArm", "LeftHand", "LeftFingerBase", "LeftHandIndex1", "LThumb"});
  assign(kRArm,
         {"RightArm", "RightForeArm", "RightHand", "RightFingerBase", "RightHandIndex1", "RThumb"});
  assign(kLLeg, {"LeftUpLeg", "LeftLeg"});
  assign(kRLeg, {"RightUpLeg", "RightLeg"});
  assign(kLFoot, {"LeftFoot", "LeftToeBase"});
  assign(kRFoot, {"RightFoot", "RightToeBase"});
  // Each vertex belongs to the chain of its nearest bone.
  const int nv = mesh.vertex_count();
  std::vector<int> vchain(static_cast<std::size_t>(nv), kNone);
  for (int i = 0; i < nv; ++i) {
    const Vector3d p = row3(mesh.V, i);
    double best = 1e300;
    for (const auto& [parent, child] : skeleton.bones()) {
      if (chain[static_cast<std::size_t>(parent)] == kNone) continue;
      if ((P.row(child) - P.row(parent)).norm() < 1e-9) continue;
      const double d = segment_distance(p, P.row(parent).transpose(), P.row(child).transpose());
      if (d < best) {
        best = d;
        vchain[static_cast<std::size_t>(i)] = chain[static_cast<std::size_t>(parent)];
      }
    }
  }
  const double m = options.margin;
  // A ring perpendicular to axis n at c, sized by the chain's vertices in the slab |(x-c).n| < s.
  auto fit_ring = [&](std::initializer_list<int> chains, const Vector3d& c, const Vector3d& n_in,
                      double slab, double min_half) {
    Ring r;
    const Vector3d n = n_in.normalized();
    Vector3d fwd = Vector3d::UnitZ() - Vector3d::UnitZ().dot(n) * n;
    if (fwd.norm() < 1e-6) fwd = Vector3d::UnitX() - Vector3d::UnitX().dot(n) * n;
    r.c = c;
    r.w = fwd.normalized();
    r.u = n.cross(r.w);
    r.umin = r.wmin = -min_half;
    r.umax = r.wmax = min_half;
    for (int i = 0; i < nv; ++i) {
      if (std::find(chains.begin(), chains.end(), vchain[static_cast<std::size_t>(i)]) ==
          chains.end()) {
        continue;
      }
      const Vector3d d = row3(mesh.V, i) - c;
      if (std::abs(d.dot(n)) > slab) continue;
      r.umin = std::min(r.umin, d.dot(r.u) - m);
      r.umax = std::max(r.umax, d.dot(r.u) + m);
      r.wmin = std::min(r.wmin, d.dot(r.w) - m);
      r.wmax = std::max(r.wmax, d.dot(r.w) + m);
    }
    return r;
  };
  // Extent of a chain's vertices (for the torso rings and the feet).
  auto chain_bounds = [&](std::initializer_list<int> chains, double ylo, double yhi) {
    Eigen::Matrix<double, 2, 3> b;
    b.row(0).setConstant(1e300);
    b.row(1).setConstant(-1e300);
    for (int i = 0; i < nv; ++i) {
      if (std::find(chains.begin(), chains.end(), vchain[static_cast<std::size_t>(i)]) ==
          chains.end()) {
        continue;
      }
      const double y = mesh.V(i, 1);
      if (y < ylo || y > yhi) continue;
      b.row(0) = b.row(0).cwiseMin(mesh.V.row(i));
      b.row(1) = b.row(1).cwiseMax(mesh.V.row(i));
    }
    return b;
  };

  const Vector3d hips = pos("Hips"), spine = pos("Spine"), spine1 = pos("Spine1");
  const Vector3d head = pos("Head"), larm = pos("LeftArm"), rarm = pos("RightArm");
  const auto torso_all = chain_bounds({kTorso}, -1e300, 1e300);
  const double up = (head - hips).norm();
  // Torso ring heights: bottom of the pelvis, waist, armpit, shoulder top.
  const double y_arm = 0.5 * (larm.y() + rarm.y());
  constexpr int kRings = 5, kTop = kRings - 1, kArmBand = kRings - 2;
  // The bottom ring sits below the crotch (where the thighs blend into the pelvis).
  double crotch = torso_all(0, 1);
  const double mid_x = 0.5 * (torso_all(0, 0) + torso_all(1, 0));
  const double crotch_half = 0.15 * 0.5 * (torso_all(1, 0) - torso_all(0, 0));
  for (int i = 0; i < nv; ++i) {
    if (std::abs(mesh.V(i, 0) - mid_x) < crotch_half && mesh.V(i, 1) < hips.y()) {
      crotch = std::min(crotch, mesh.V(i, 1));
    }
  }
  const double ys[kRings] = {
      crotch - m, hips.y(), spine.y(), y_arm - 0.12 * up,
      std::max(y_arm + 0.12 * up, spine1.y() + 0.35 * (head.y() - spine1.y()))};
  Builder B;
  std::array<std::array<int, 8>, kRings> torso{};
  for (int k = 0; k < kRings; ++k) {
    // Each ring holds the widest part of the torso (and thighs, at the hip) between its
    // neighbours, so the linear bands in between enclose the bulges.
    const double lo = k == 0 ? ys[0] : 0.5 * (ys[k - 1] + ys[k]);
    const double hi = k == kTop ? ys[k] : 0.5 * (ys[k] + ys[k + 1]);
    auto b = k <= 1 ? chain_bounds({kTorso, kLLeg, kRLeg}, lo, hi) : chain_bounds({kTorso}, lo, hi);
    if (b(0, 0) > b(1, 0)) b = torso_all;
    const double xl = b(0, 0) - m, xr = b(1, 0) + m, zb = b(0, 2) - m, zf = b(1, 2) + m;
    const double cx = 0.5 * (xl + xr);
    double inner = 0.15 * (xr - xl) * 0.5;
    if (k == kTop) {
      // The neck rises from the middle quad of the top: size it to the neck.
      const Ring neck = fit_ring({kHead}, head, Vector3d::UnitY(), 0.06 * up, 0.01);
      inner = std::max(std::max(-neck.umin, neck.umax), inner);
    }
    // Corners around the ring: front x = xl, cx-inner, cx+inner, xr; then back reversed.
    const double xs[4] = {xl, cx - inner, cx + inner, xr};
    for (int c = 0; c < 4; ++c)
      torso[static_cast<std::size_t>(k)][static_cast<std::size_t>(c)] = B.add({xs[c], ys[k], zf});
    for (int c = 0; c < 4; ++c)
      torso[static_cast<std::size_t>(k)][static_cast<std::size_t>(4 + c)] =
          B.add({xs[3 - c], ys[k], zb});
  }
  // Side bands; the x = +-max faces of the top band are the arm roots.
  for (int k = 0; k < kTop; ++k) {
    for (int c = 0; c < 8; ++c) {
      const int n = (c + 1) % 8;
      if (k == kArmBand && (c == 3 || c == 7)) continue;  // F3-B3 (left, +X) and B0-F0 (right)
      B.quads.push_back({torso[static_cast<std::size_t>(k)][static_cast<std::size_t>(c)],
                         torso[static_cast<std::size_t>(k)][static_cast<std::size_t>(n)],
                         torso[static_cast<std::size_t>(k + 1)][static_cast<std::size_t>(n)],
                         torso[static_cast<std::size_t>(k + 1)][static_cast<std::size_t>(c)]});
    }
  }
  auto T = [&](int k, int c) {
    return torso[static_cast<std::size_t>(k)][static_cast<std::size_t>(c)];
  };
  // Caps: front F0..F3 = 0..3, back B3..B0 = 4..7 (B_i = 7 - i).
  auto cap_quad = [&](int k, int i) {  // the quad between x columns i and i+1
    return std::array<int, 4>{T(k, i), T(k, i + 1), T(k, 7 - (i + 1)), T(k, 7 - i)};
  };
  B.quads.push_back(cap_quad(0, 1));     // crotch
  B.quads.push_back(cap_quad(kTop, 0));  // shoulder tops
  B.quads.push_back(cap_quad(kTop, 2));

  // Neck and head.
  const Vector3d head_end =
      P.row(skeleton.joint(J("Head")).children.empty() ? J("Head")
                                                       : skeleton.joint(J("Head")).children.front())
          .transpose();
  const Vector3d hn =
      (head_end - head).norm() > 1e-9 ? (head_end - head).normalized() : Vector3d::UnitY();
  const auto head_b = chain_bounds({kHead}, head.y(), 1e300);
  const double head_top = head_b(1, 1);
  const double head_len = std::max(head_top - head.y(), 0.05 * up);
  Ring crown = fit_ring({kHead}, head + 0.8 * head_len * hn, hn, 0.1 * head_len, 0.01);
  crown.c = head + (head_len + m) * hn;
  B.extrude(cap_quad(kTop, 1),
            {fit_ring({kHead}, head, hn, 0.05 * up, 0.01),
             fit_ring({kHead}, head + 0.45 * head_len * hn, hn, 0.2 * head_len, 0.01), crown});
  // Arms: the left arm (+X) roots on the F3-B3 side of the top band.
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    const Vector3d arm = pos(left ? "LeftArm" : "RightArm");
    const Vector3d elbow = pos(left ? "LeftForeArm" : "RightForeArm");
    const Vector3d wrist = pos(left ? "LeftHand" : "RightHand");
    const int ch = left ? kLArm : kRArm;
    const Vector3d dir = (wrist - arm).normalized();
    // Hand tip: the farthest arm-chain vertex along the arm.
    double reach = 0;
    for (int i = 0; i < nv; ++i) {
      if (vchain[static_cast<std::size_t>(i)] == ch) {
        reach = std::max(reach, (row3(mesh.V, i) - wrist).dot(dir));
      }
    }
    const double fore = (wrist - elbow).norm();
    const std::array<int, 4> root =
        left ? std::array<int, 4>{T(kArmBand, 3), T(kTop, 3), T(kTop, 4), T(kArmBand, 4)}
             : std::array<int, 4>{T(kArmBand, 7), T(kTop, 7), T(kTop, 0), T(kArmBand, 0)};
    Ring tip = fit_ring({ch}, wrist + 0.75 * reach * dir, dir, 0.1 * reach, 0.005);
    tip.c = wrist + (reach + m) * dir;
    B.extrude(root, {fit_ring({ch}, elbow, dir, 0.25 * fore, 0.01),
                     fit_ring({ch}, wrist, dir, 0.15 * fore, 0.01),
                     fit_ring({ch}, wrist + 0.5 * reach * dir, dir, 0.25 * reach, 0.01), tip});
  }
  // Legs from the outer bottom quads, ending in a box around the foot.
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    const Vector3d hip = pos(left ? "LeftUpLeg" : "RightUpLeg");
    const Vector3d knee = pos(left ? "LeftLeg" : "RightLeg");
    const Vector3d ankle = pos(left ? "LeftFoot" : "RightFoot");
    const int ch = left ? kLLeg : kRLeg;
    const int fch = left ? kLFoot : kRFoot;
    const Vector3d dir = (ankle - hip).normalized();
    const double thigh = (knee - hip).norm();
    // The foot box: everything of this leg below the ankle, whichever bone it is nearest to
    // (on a coarse mesh the foot's vertices may all be nearest to the shin).
    auto fb = chain_bounds({ch, fch}, -1e300, ankle.y() + 0.02 * up);
    const auto fb_foot = chain_bounds({fch}, -1e300, 1e300);
    if (fb_foot(0, 0) <= fb_foot(1, 0)) {
      fb.row(0) = fb.row(0).cwiseMin(fb_foot.row(0));
      fb.row(1) = fb.row(1).cwiseMax(fb_foot.row(1));
    }
    if (fb(0, 0) > fb(1, 0)) {  // no vertex at all: a small box around the ankle
      fb.row(0) = ankle.transpose().array() - m;
      fb.row(1) = ankle.transpose().array() + m;
    }
    Ring sole;
    sole.c = Vector3d(0.5 * (fb(0, 0) + fb(1, 0)), fb(0, 1) - m, 0.5 * (fb(0, 2) + fb(1, 2)));
    sole.u = Vector3d::UnitX();
    sole.w = Vector3d::UnitZ();
    sole.umin = fb(0, 0) - m - sole.c.x();
    sole.umax = fb(1, 0) + m - sole.c.x();
    sole.wmin = fb(0, 2) - m - sole.c.z();
    sole.wmax = fb(1, 2) + m - sole.c.z();
    // The legs' cages must not cross the body's midplane (they would intersect each other).
    const double gap = 0.25 * std::abs(B.v[static_cast<std::size_t>(T(0, 2))].x() -
                                       B.v[static_cast<std::size_t>(T(0, 1))].x());
    const double mid = 0.5 * (B.v[static_cast<std::size_t>(T(0, 2))].x() +
                              B.v[static_cast<std::size_t>(T(0, 1))].x());
    auto keep_side = [&](Ring r) {
      for (double* e : {&r.umin, &r.umax}) {
        const double x = r.c.x() + *e * r.u.x();
        if (left && x < mid + gap) *e = (mid + gap - r.c.x()) / r.u.x();
        if (!left && x > mid - gap) *e = (mid - gap - r.c.x()) / r.u.x();
      }
      return r;
    };
    // Leg roots: columns 2-3 (+X, left) and 0-1 (right) of the bottom ring.
    const std::array<int, 4> root = left ? cap_quad(0, 2) : cap_quad(0, 0);
    // The thigh ring halfway between the crotch ring and the knee.
    const double t_mid =
        std::clamp((hip.y() - 0.5 * (ys[0] + knee.y())) / (hip.y() - knee.y()), 0.2, 0.8);
    B.extrude(root,
              {keep_side(fit_ring({ch}, hip + t_mid * thigh * dir, dir, 0.2 * thigh, 0.01)),
               keep_side(fit_ring({ch}, knee, dir, 0.15 * thigh, 0.01)),
               fit_ring({ch, fch}, ankle + 0.3 * (sole.c - ankle), dir, 0.1 * thigh, 0.01), sole});
  }
  (void)chain_bounds;
  TriMesh cage;
  cage.V.resize(static_cast<Eigen::Index>(B.v.size()), 3);
  for (std::size_t i = 0; i < B.v.size(); ++i) cage.V.row(static_cast<Eigen::Index>(i)) = B.v[i];
  cage.F.resize(static_cast<Eigen::Index>(2 * B.quads.size()), 3);
  for (std::size_t q = 0; q < B.quads.size(); ++q) {
    const auto& Q = B.quads[q];
    // Split along the shorter diagonal for better-shaped faces.
    const double d02 =
        (B.v[static_cast<std::size_t>(Q[0])] - B.v[static_cast<std::size_t>(Q[2])]).norm();
    const double d13 =
        (B.v[static_cast<std::size_t>(Q[1])] - B.v[static_cast<std::size_t>(Q[3])]).norm();
    const auto r = static_cast<Eigen::Index>(2 * q);
    if (d02 <= d13) {
      cage.F.row(r) << Q[0], Q[1], Q[2];
      cage.F.row(r + 1) << Q[0], Q[2], Q[3];
    } else {
      cage.F.row(r) << Q[0], Q[1], Q[3];
      cage.F.row(r + 1) << Q[1], Q[2], Q[3];
    }
  }
  orient_outward(cage);
  {
    const auto r0 = check_cage(cage, mesh.V, 0.0);
    log::get("surface")->debug("humanoid cage before inflation: {}", r0.summary());
  }
  if (options.max_iterations > 0 &&
      inflate_to_enclose(cage, mesh.V, 0.05 * m, options.max_iterations) < 0) {
    throw std::invalid_argument("humanoid cage: could not enclose the mesh after " +
                                std::to_string(options.max_iterations) + " passes");
  }
  return cage;
}

}  // namespace toonstage::surface
