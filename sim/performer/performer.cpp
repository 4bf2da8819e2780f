#include "sim/performer/performer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <stdexcept>
#include <unordered_map>

namespace toonstage::sim {
namespace {

using Eigen::Vector3d;
using motion::Channel;

constexpr double kPi = std::numbers::pi;

const std::vector<Channel> kRootChannels = {Channel::kXposition, Channel::kYposition,
                                            Channel::kZposition, Channel::kZrotation,
                                            Channel::kYrotation, Channel::kXrotation};
const std::vector<Channel> kJointChannels = {Channel::kZrotation, Channel::kYrotation,
                                             Channel::kXrotation};

constexpr double kHipHeight = 0.95;

// One body primitive of the implicit surface, attached to the joint that carries its skin.
struct Primitive {
  enum class Kind { kCapsule, kEllipsoid } kind;
  std::string joint;
  BodyPart part;
  Vector3d a, b;          // capsule segment / ellipsoid centre in a
  double ra = 0, rb = 0;  // capsule radii at a and b
  Vector3d radii = Vector3d::Zero();

  double sdf(const Vector3d& p) const {
    if (kind == Kind::kCapsule) {
      const Vector3d ab = b - a;
      const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      return (p - (a + t * ab)).norm() - (ra + t * (rb - ra));
    }
    // Ellipsoid: a first-order distance estimate, exact on the surface and good near it.
    const Vector3d q = (p - a).cwiseQuotient(radii);
    const double k0 = q.norm();
    const double k1 = (p - a).cwiseQuotient(radii.cwiseProduct(radii)).norm();
    if (k1 < 1e-12) return -radii.minCoeff();
    return k0 * (k0 - 1.0) / k1;
  }
};

struct Body {
  motion::Skeleton skeleton;
  Eigen::MatrixX3d rest;  // rest joint positions
  std::vector<Primitive> prims;
  std::vector<int> prim_joint;  // skeleton index of each primitive's joint
};

Vector3d at(const Body& body, const char* joint) {
  const int j = body.skeleton.find(joint);
  return body.rest.row(j).transpose();
}

Body build_body() {
  Body body;
  body.skeleton = performer_skeleton();
  body.rest = motion::rest_positions(body.skeleton);
  auto& P = body.prims;
  auto capsule = [&](const char* joint, BodyPart part, Vector3d a, Vector3d b, double ra,
                     double rb) {
    P.push_back({Primitive::Kind::kCapsule, joint, part, a, b, ra, rb, Vector3d::Zero()});
  };
  auto ellipsoid = [&](const char* joint, BodyPart part, Vector3d c, Vector3d radii) {
    P.push_back({Primitive::Kind::kEllipsoid, joint, part, c, c, 0, 0, radii});
  };
  // Trunk.
  ellipsoid("Hips", BodyPart::kPelvis, at(body, "Hips") + Vector3d(0, -0.03, 0),
            {0.165, 0.11, 0.115});
  capsule("LowerBack", BodyPart::kTorso, at(body, "Hips") + Vector3d(0, 0.02, 0), at(body, "Spine"),
          0.13, 0.135);
  capsule("Spine", BodyPart::kTorso, at(body, "Spine"), at(body, "Spine1"), 0.135, 0.14);
  ellipsoid("Spine1", BodyPart::kTorso, at(body, "Spine1") + Vector3d(0, 0.08, 0),
            {0.19, 0.14, 0.125});
  capsule("Neck", BodyPart::kTorso, at(body, "Spine1") + Vector3d(0, 0.1, 0), at(body, "Neck1"),
          0.07, 0.055);
  capsule("Neck1", BodyPart::kHead, at(body, "Neck1"), at(body, "Head"), 0.05, 0.05);
  ellipsoid("Head", BodyPart::kHead, at(body, "Head") + Vector3d(0, 0.13, 0.01),
            {0.125, 0.145, 0.13});
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    const std::string L = left ? "Left" : "Right";
    const std::string S = left ? "L" : "R";
    const double sx = left ? 1.0 : -1.0;
    const BodyPart arm = left ? BodyPart::kLeftArm : BodyPart::kRightArm;
    const BodyPart hand = left ? BodyPart::kLeftHand : BodyPart::kRightHand;
    const BodyPart leg = left ? BodyPart::kLeftLeg : BodyPart::kRightLeg;
    const BodyPart foot = left ? BodyPart::kLeftFoot : BodyPart::kRightFoot;
    auto j = [&](const std::string& name) { return at(body, name.c_str()); };
    // Joint names must outlive the primitives: keep them as std::string in Primitive.
    P.push_back({Primitive::Kind::kCapsule, L + "Shoulder", BodyPart::kTorso,
                 j(L + "Shoulder") + Vector3d(sx * 0.06, 0.08, 0), j(L + "Arm"), 0.075, 0.062,
                 Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, L + "Arm", arm, j(L + "Arm"), j(L + "ForeArm"), 0.058,
                 0.047, Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, L + "ForeArm", arm, j(L + "ForeArm"), j(L + "Hand"),
                 0.045, 0.036, Vector3d::Zero()});
    P.push_back({Primitive::Kind::kEllipsoid,
                 L + "Hand",
                 hand,
                 j(L + "Hand") + Vector3d(sx * 0.055, 0, 0),
                 {},
                 0,
                 0,
                 {0.065, 0.032, 0.05}});
    P.push_back({Primitive::Kind::kCapsule, L + "FingerBase", hand,
                 j(L + "FingerBase") + Vector3d(sx * 0.07, 0, 0), j(L + "HandIndex1"), 0.03, 0.028,
                 Vector3d::Zero()});
    P.back().b = j(L + "HandIndex1") + Vector3d(sx * 0.04, 0, 0);
    P.push_back({Primitive::Kind::kCapsule, S + "Thumb", hand,
                 j(S + "Thumb") + Vector3d(sx * 0.03, 0, 0.02),
                 j(S + "Thumb") + Vector3d(sx * 0.06, 0, 0.065), 0.022, 0.02, Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, S + "HipJoint", BodyPart::kPelvis,
                 j(S + "HipJoint") + Vector3d(sx * 0.03, -0.02, 0), j(L + "UpLeg"), 0.1, 0.095,
                 Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, L + "UpLeg", leg, j(L + "UpLeg"), j(L + "Leg"), 0.088,
                 0.06, Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, L + "Leg", leg, j(L + "Leg"), j(L + "Foot"), 0.058,
                 0.042, Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, L + "Foot", foot,
                 j(L + "Foot") + Vector3d(0, -0.02, -0.03), j(L + "ToeBase") + Vector3d(0, 0, 0),
                 0.05, 0.045, Vector3d::Zero()});
    P.push_back({Primitive::Kind::kCapsule, L + "ToeBase", foot, j(L + "ToeBase"),
                 j(L + "ToeBase") + Vector3d(0, 0.0, 0.055), 0.042, 0.036, Vector3d::Zero()});
  }
  (void)capsule;
  for (const auto& p : body.prims) {
    const int j = body.skeleton.find(p.joint);
    if (j < 0) throw std::logic_error("performer: primitive on unknown joint " + p.joint);
    body.prim_joint.push_back(j);
  }
  return body;
}

const Body& body() {
  static const Body b = build_body();
  return b;
}

double smooth_min(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

double field(const Body& b, const Vector3d& p, double blend) {
  double d = 1e9;
  for (const auto& prim : b.prims) d = smooth_min(d, prim.sdf(p), blend);
  return d;
}

int nearest_primitive(const Body& b, const Vector3d& p) {
  int best = 0;
  double best_d = 1e300;
  for (std::size_t i = 0; i < b.prims.size(); ++i) {
    const double d = b.prims[i].sdf(p);
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  return best;
}

// Marching tetrahedra over a Freudenthal (Kuhn) split of each grid cube: every cube is cut into
// six tetrahedra along its main diagonal, a split that matches across neighbouring cubes, so the
// piecewise-linear zero set is a closed manifold wherever the field is positive on the border.
surface::TriMesh extract(const Body& b, double h, double blend) {
  const Eigen::Vector3d lo = b.rest.colwise().minCoeff().transpose() - Vector3d::Constant(0.3);
  const Eigen::Vector3d hi = b.rest.colwise().maxCoeff().transpose() + Vector3d::Constant(0.3);
  const Eigen::Vector3i n = ((hi - lo) / h).array().ceil().cast<int>() + 1;
  const std::int64_t nx = n.x(), ny = n.y(), nz = n.z();
  std::vector<double> f(static_cast<std::size_t>(nx * ny * nz));
  auto gid = [&](std::int64_t i, std::int64_t j, std::int64_t k) { return i + nx * (j + ny * k); };
  auto gpos = [&](std::int64_t g) {
    const std::int64_t i = g % nx, j = (g / nx) % ny, k = g / (nx * ny);
    return Vector3d(lo.x() + h * static_cast<double>(i), lo.y() + h * static_cast<double>(j),
                    lo.z() + h * static_cast<double>(k));
  };
  // Values too close to zero would put surface vertices on grid points (degenerate triangles).
  const double eps = 0.05 * h;
  for (std::int64_t g = 0; g < nx * ny * nz; ++g) {
    double v = field(b, gpos(g), blend);
    if (std::abs(v) < eps) v = v < 0 ? -eps : eps;
    f[static_cast<std::size_t>(g)] = v;
  }
  std::unordered_map<std::uint64_t, int> edge_vertex;
  std::vector<Vector3d> verts;
  std::vector<Eigen::Vector3i> tris;
  auto vertex_on = [&](std::int64_t ga, std::int64_t gb) {
    const auto a = static_cast<std::uint64_t>(std::min(ga, gb));
    const auto c = static_cast<std::uint64_t>(std::max(ga, gb));
    const std::uint64_t key = a * static_cast<std::uint64_t>(nx * ny * nz) + c;
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double fa = f[static_cast<std::size_t>(ga)], fb = f[static_cast<std::size_t>(gb)];
    const double t = fa / (fa - fb);
    verts.push_back(gpos(ga) + t * (gpos(gb) - gpos(ga)));
    const int id = static_cast<int>(verts.size()) - 1;
    edge_vertex.emplace(key, id);
    return id;
  };
  auto emit = [&](int v0, int v1, int v2, const Vector3d& outward) {
    const Vector3d nrm =
        (verts[static_cast<std::size_t>(v1)] - verts[static_cast<std::size_t>(v0)])
            .cross(verts[static_cast<std::size_t>(v2)] - verts[static_cast<std::size_t>(v0)]);
    if (nrm.dot(outward) < 0) std::swap(v1, v2);
    tris.emplace_back(v0, v1, v2);
  };
  static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (std::int64_t k = 0; k + 1 < nz; ++k) {
    for (std::int64_t j = 0; j + 1 < ny; ++j) {
      for (std::int64_t i = 0; i + 1 < nx; ++i) {
        // Quick reject: a cube whose corners all share a sign has no surface (the PL field is
        // linear inside each tetrahedron, so corner signs decide).
        bool any_in = false, any_out = false;
        for (int c = 0; c < 8; ++c) {
          const double v =
              f[static_cast<std::size_t>(gid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)))];
          (v < 0 ? any_in : any_out) = true;
        }
        if (!any_in || !any_out) continue;
        for (const auto& perm : perms) {
          std::int64_t idx[3] = {i, j, k};
          std::int64_t g[4];
          g[0] = gid(idx[0], idx[1], idx[2]);
          for (int s = 0; s < 3; ++s) {
            ++idx[perm[s]];
            g[s + 1] = gid(idx[0], idx[1], idx[2]);
          }
          int in[4], out[4], ni = 0, no = 0;
          for (int c = 0; c < 4; ++c) {
            if (f[static_cast<std::size_t>(g[c])] < 0)
              in[ni++] = c;
            else
              out[no++] = c;
          }
          if (ni == 0 || no == 0) continue;
          Vector3d cin = Vector3d::Zero(), cout = Vector3d::Zero();
          for (int c = 0; c < ni; ++c) cin += gpos(g[in[c]]) / ni;
          for (int c = 0; c < no; ++c) cout += gpos(g[out[c]]) / no;
          const Vector3d outward = cout - cin;
          if (ni == 1 || no == 1) {
            const int apex = ni == 1 ? in[0] : out[0];
            const int* others = ni == 1 ? out : in;
            emit(vertex_on(g[apex], g[others[0]]), vertex_on(g[apex], g[others[1]]),
                 vertex_on(g[apex], g[others[2]]), outward);
          } else {
            const int q0 = vertex_on(g[in[0]], g[out[0]]);
            const int q1 = vertex_on(g[in[0]], g[out[1]]);
            const int q2 = vertex_on(g[in[1]], g[out[1]]);
            const int q3 = vertex_on(g[in[1]], g[out[0]]);
            emit(q0, q1, q2, outward);
            emit(q0, q2, q3, outward);
          }
        }
      }
    }
  }
  // Keep the largest connected component (a thin feature below the grid spacing could leave an
  // island).
  std::vector<int> parent(verts.size());
  for (std::size_t v = 0; v < parent.size(); ++v) parent[v] = static_cast<int>(v);
  auto find = [&](int x) {
    while (parent[static_cast<std::size_t>(x)] != x) {
      parent[static_cast<std::size_t>(x)] =
          parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
      x = parent[static_cast<std::size_t>(x)];
    }
    return x;
  };
  for (const auto& t : tris) {
    parent[static_cast<std::size_t>(find(t[1]))] = find(t[0]);
    parent[static_cast<std::size_t>(find(t[2]))] = find(t[0]);
  }
  std::unordered_map<int, int> size;
  for (const auto& t : tris) ++size[find(t[0])];
  int best = -1, best_n = -1;
  for (const auto& [root, count] : size) {
    if (count > best_n) best = root, best_n = count;
  }
  std::vector<int> remap(verts.size(), -1);
  surface::TriMesh mesh;
  int nv = 0;
  for (std::size_t v = 0; v < verts.size(); ++v) {
    if (find(static_cast<int>(v)) == best) remap[v] = nv++;
  }
  mesh.V.resize(nv, 3);
  for (std::size_t v = 0; v < verts.size(); ++v) {
    if (remap[v] >= 0) mesh.V.row(remap[v]) = verts[v].transpose();
  }
  int nf = 0;
  for (const auto& t : tris) nf += find(t[0]) == best ? 1 : 0;
  mesh.F.resize(nf, 3);
  nf = 0;
  for (const auto& t : tris) {
    if (find(t[0]) != best) continue;
    for (int c = 0; c < 3; ++c) mesh.F(nf, c) = remap[static_cast<std::size_t>(t[c])];
    ++nf;
  }
  return mesh;
}

struct Chart {
  Vector3d origin, axis, ref;  // cylinder axis and the angle's zero direction
  double lo, hi;               // extent along the axis
};

Chart part_chart(BodyPart part) {
  const Body& b = body();
  auto J = [&](const char* n) { return at(b, n); };
  switch (part) {
    case BodyPart::kHead: return {J("Neck1"), Vector3d::UnitY(), Vector3d::UnitZ(), 0.0, 0.45};
    case BodyPart::kTorso: return {J("Hips"), Vector3d::UnitY(), Vector3d::UnitZ(), 0.0, 0.45};
    case BodyPart::kPelvis: return {J("Hips"), Vector3d::UnitY(), Vector3d::UnitZ(), -0.2, 0.1};
    case BodyPart::kLeftArm:
      return {J("LeftArm"), Vector3d::UnitX(), Vector3d::UnitZ(), -0.1, 0.55};
    case BodyPart::kRightArm:
      return {J("RightArm"), -Vector3d::UnitX(), Vector3d::UnitZ(), -0.1, 0.55};
    case BodyPart::kLeftHand:
      return {J("LeftHand"), Vector3d::UnitX(), Vector3d::UnitZ(), -0.05, 0.22};
    case BodyPart::kRightHand:
      return {J("RightHand"), -Vector3d::UnitX(), Vector3d::UnitZ(), -0.05, 0.22};
    case BodyPart::kLeftLeg:
      return {J("LeftUpLeg"), -Vector3d::UnitY(), Vector3d::UnitZ(), -0.1, 0.9};
    case BodyPart::kRightLeg:
      return {J("RightUpLeg"), -Vector3d::UnitY(), Vector3d::UnitZ(), -0.1, 0.9};
    case BodyPart::kLeftFoot:
      return {J("LeftFoot"), Vector3d::UnitZ(), Vector3d::UnitY(), -0.1, 0.25};
    case BodyPart::kRightFoot:
      return {J("RightFoot"), Vector3d::UnitZ(), Vector3d::UnitY(), -0.1, 0.25};
  }
  return {Vector3d::Zero(), Vector3d::UnitY(), Vector3d::UnitZ(), 0, 1};
}

Eigen::Vector2d chart_uv(BodyPart part, const Vector3d& p) {
  const Chart c = part_chart(part);
  const Vector3d d = p - c.origin;
  const double along = d.dot(c.axis);
  const Vector3d radial = d - along * c.axis;
  const Vector3d ref2 = c.axis.cross(c.ref);
  const double angle = std::atan2(radial.dot(ref2), radial.dot(c.ref));  // [-pi, pi]
  const double u = (angle + kPi) / (2 * kPi);
  const double v = std::clamp((along - c.lo) / (c.hi - c.lo), 0.0, 1.0);
  const int tile = static_cast<int>(part);
  const double tu = tile % 4, tv = tile / 4;
  // A small gutter keeps neighbouring tiles apart under texture filtering.
  return {(tu + 0.02 + 0.96 * u) / 4.0, (tv + 0.02 + 0.96 * v) / 3.0};
}

}  // namespace

const char* body_part_name(BodyPart part) {
  switch (part) {
    case BodyPart::kHead: return "head";
    case BodyPart::kTorso: return "torso";
    case BodyPart::kPelvis: return "pelvis";
    case BodyPart::kLeftArm: return "left_arm";
    case BodyPart::kRightArm: return "right_arm";
    case BodyPart::kLeftHand: return "left_hand";
    case BodyPart::kRightHand: return "right_hand";
    case BodyPart::kLeftLeg: return "left_leg";
    case BodyPart::kRightLeg: return "right_leg";
    case BodyPart::kLeftFoot: return "left_foot";
    case BodyPart::kRightFoot: return "right_foot";
  }
  return "?";
}

motion::Skeleton performer_skeleton() {
  motion::Skeleton s;
  const int hips = s.add_joint("Hips", -1, {0, kHipHeight, 0}, kRootChannels);
  for (int side = 0; side < 2; ++side) {
    const std::string L = side == 0 ? "Left" : "Right";
    const std::string S = side == 0 ? "L" : "R";
    const double sx = side == 0 ? 1.0 : -1.0;
    const int hip = s.add_joint(S + "HipJoint", hips, {0, 0, 0}, kJointChannels);
    const int up = s.add_joint(L + "UpLeg", hip, {sx * 0.10, -0.06, 0}, kJointChannels);
    const int knee = s.add_joint(L + "Leg", up, {0, -0.405, 0.0}, kJointChannels);
    const int ankle = s.add_joint(L + "Foot", knee, {0, -0.405, 0}, kJointChannels);
    const int toe = s.add_joint(L + "ToeBase", ankle, {0, -0.05, 0.12}, kJointChannels);
    s.add_joint("End Site", toe, {0, 0, 0.06}, {}, true);
  }
  const int lower = s.add_joint("LowerBack", hips, {0, 0, 0}, kJointChannels);
  const int spine = s.add_joint("Spine", lower, {0, 0.10, 0}, kJointChannels);
  const int spine1 = s.add_joint("Spine1", spine, {0, 0.12, 0}, kJointChannels);
  const int neck = s.add_joint("Neck", spine1, {0, 0, 0}, kJointChannels);
  const int neck1 = s.add_joint("Neck1", neck, {0, 0.20, 0}, kJointChannels);
  const int head = s.add_joint("Head", neck1, {0, 0.08, 0}, kJointChannels);
  s.add_joint("End Site", head, {0, 0.29, 0}, {}, true);
  for (int side = 0; side < 2; ++side) {
    const std::string L = side == 0 ? "Left" : "Right";
    const std::string S = side == 0 ? "L" : "R";
    const double sx = side == 0 ? 1.0 : -1.0;
    const int shoulder = s.add_joint(L + "Shoulder", spine1, {0, 0, 0}, kJointChannels);
    const int arm = s.add_joint(L + "Arm", shoulder, {sx * 0.17, 0.16, 0}, kJointChannels);
    const int fore = s.add_joint(L + "ForeArm", arm, {sx * 0.27, 0, 0}, kJointChannels);
    const int hand = s.add_joint(L + "Hand", fore, {sx * 0.25, 0, 0}, kJointChannels);
    const int finger = s.add_joint(L + "FingerBase", hand, {0, 0, 0}, kJointChannels);
    const int index = s.add_joint(L + "HandIndex1", finger, {sx * 0.08, 0, 0}, kJointChannels);
    s.add_joint("End Site", index, {sx * 0.05, 0, 0}, {}, true);
    const int thumb = s.add_joint(S + "Thumb", hand, {0, 0, 0}, kJointChannels);
    s.add_joint("End Site", thumb, {sx * 0.05, 0, 0.05}, {}, true);
  }
  return s;
}

BodyPart body_part_at(const Eigen::Vector3d& p) {
  const Body& b = body();
  return b.prims[static_cast<std::size_t>(nearest_primitive(b, p))].part;
}

Eigen::Vector3f part_base_colour(BodyPart part) {
  switch (part) {
    case BodyPart::kHead: return {0.85f, 0.60f, 0.45f};
    case BodyPart::kTorso: return {0.75f, 0.08f, 0.08f};
    case BodyPart::kPelvis: return {0.08f, 0.15f, 0.65f};
    case BodyPart::kLeftArm: return {0.95f, 0.45f, 0.05f};
    case BodyPart::kRightArm: return {0.05f, 0.60f, 0.75f};
    case BodyPart::kLeftHand: return {0.95f, 0.95f, 0.55f};
    case BodyPart::kRightHand: return {0.92f, 0.92f, 0.92f};
    case BodyPart::kLeftLeg: return {0.10f, 0.55f, 0.15f};
    case BodyPart::kRightLeg: return {0.45f, 0.15f, 0.60f};
    case BodyPart::kLeftFoot: return {0.40f, 0.22f, 0.08f};
    case BodyPart::kRightFoot: return {0.20f, 0.20f, 0.20f};
  }
  return {0.5f, 0.5f, 0.5f};
}

Eigen::Vector3f pattern_colour(const Eigen::Vector3d& p) {
  const BodyPart part = body_part_at(p);
  const Eigen::Vector3f base = part_base_colour(part);
  auto stripe = [](double s, double period, double width) {
    const double m = s / period - std::floor(s / period);
    return m < width / period;
  };
  switch (part) {
    case BodyPart::kHead: {
      // Two eyes on the face (white, black pupils) so the front is recognisable.
      const Vector3d c = at(body(), "Head") + Vector3d(0, 0.13, 0.01);
      if (p.z() > c.z() + 0.07) {
        for (double sx : {-1.0, 1.0}) {
          const double dx = p.x() - (c.x() + sx * 0.045), dy = p.y() - (c.y() + 0.025);
          const double r = std::hypot(dx, dy);
          if (r < 0.014) return {0.02f, 0.02f, 0.02f};
          if (r < 0.032) return {0.95f, 0.95f, 0.95f};
        }
      }
      return base;
    }
    case BodyPart::kTorso:
      return stripe(p.y(), 0.10, 0.04) ? Eigen::Vector3f(0.92f, 0.92f, 0.92f) : base;
    case BodyPart::kLeftArm:
      return stripe(std::abs(p.x()), 0.10, 0.035) ? Eigen::Vector3f(1.0f, 0.85f, 0.45f) : base;
    case BodyPart::kRightArm:
      return stripe(std::abs(p.x()), 0.10, 0.035) ? Eigen::Vector3f(0.65f, 0.92f, 1.0f) : base;
    case BodyPart::kLeftLeg:
      return stripe(p.y(), 0.12, 0.04) ? Eigen::Vector3f(0.65f, 0.92f, 0.35f) : base;
    case BodyPart::kRightLeg:
      return stripe(p.y(), 0.12, 0.04) ? Eigen::Vector3f(0.85f, 0.65f, 0.95f) : base;
    default: return base;
  }
}

Performer make_performer(const PerformerOptions& options) {
  if (options.target_vertices < 800 || options.target_vertices > 80000) {
    throw std::invalid_argument("performer: target_vertices must be in [800, 80000]");
  }
  if (!(options.blend >= 0.005 && options.blend <= 0.08)) {
    throw std::invalid_argument("performer: blend must be in [0.005, 0.08] m");
  }
  if (!(options.weight_falloff >= 0.002 && options.weight_falloff <= 0.05)) {
    throw std::invalid_argument("performer: weight_falloff must be in [0.002, 0.05] m");
  }
  if (options.max_influences < 1 || options.max_influences > 8) {
    throw std::invalid_argument("performer: max_influences must be in [1, 8]");
  }
  const Body& b = body();
  // The vertex count grows as 1/h^2: one coarse probe predicts the spacing for the budget.
  const double h0 = 0.05;
  const int n0 = extract(b, h0, options.blend).vertex_count();
  double h = h0 * std::sqrt(static_cast<double>(n0) / options.target_vertices);
  surface::TriMesh mesh = extract(b, h, options.blend);
  // One correction step (small features make the count deviate from the 1/h^2 law).
  const double ratio = static_cast<double>(mesh.vertex_count()) / options.target_vertices;
  if (ratio > 1.1 || ratio < 0.9) {
    h *= std::sqrt(ratio);
    mesh = extract(b, h, options.blend);
  }

  Performer out;
  out.skeleton = b.skeleton;
  out.grid_spacing = h;
  const int nv = mesh.vertex_count();
  mesh.N = surface::vertex_normals(mesh.V, mesh.F);
  mesh.UV.resize(nv, 2);
  mesh.C.resize(nv, 3);
  out.vertex_part.resize(static_cast<std::size_t>(nv));
  std::vector<Eigen::Triplet<double>> triplets;
  std::vector<double> per_joint(static_cast<std::size_t>(b.skeleton.size()));
  std::vector<double> d(b.prims.size());
  for (int i = 0; i < nv; ++i) {
    const Vector3d p = mesh.V.row(i).transpose();
    const BodyPart part = body_part_at(p);
    out.vertex_part[static_cast<std::size_t>(i)] = part;
    mesh.C.row(i) = pattern_colour(p).transpose();
    mesh.UV.row(i) = chart_uv(part, p).transpose();
    // Skin weights fall off with the distance to each primitive beyond the nearest one, so the
    // blend regions of the smooth union are shared between the joints that meet there.
    double dmin = 1e300;
    for (std::size_t k = 0; k < b.prims.size(); ++k) {
      d[k] = b.prims[k].sdf(p);
      dmin = std::min(dmin, d[k]);
    }
    std::fill(per_joint.begin(), per_joint.end(), 0.0);
    for (std::size_t k = 0; k < b.prims.size(); ++k) {
      per_joint[static_cast<std::size_t>(b.prim_joint[k])] +=
          std::exp(-(d[k] - dmin) / options.weight_falloff);
    }
    for (int j = 0; j < b.skeleton.size(); ++j) {
      if (per_joint[static_cast<std::size_t>(j)] > 1e-4) {
        triplets.emplace_back(i, j, per_joint[static_cast<std::size_t>(j)]);
      }
    }
  }
  surface::SkinWeights raw(nv, b.skeleton.size());
  raw.setFromTriplets(triplets.begin(), triplets.end());
  out.weights = surface::prune_weights(raw, options.max_influences, 1e-3);
  out.mesh = std::move(mesh);
  return out;
}

PerformerOptions performer_options_for_subdivisions(int subdivisions) {
  if (subdivisions < 0 || subdivisions > 3)
    throw std::invalid_argument("performer: subdivisions must be in [0, 3]");
  static constexpr int kBudget[] = {1500, 6000, 24000, 80000};
  PerformerOptions o;
  o.target_vertices = kBudget[subdivisions];
  return o;
}

motion::MotionClip performer_motion(double seconds, double rate_hz, std::uint32_t seed) {
  if (!(seconds > 0) || !(rate_hz > 0 && rate_hz <= 1000)) {
    throw std::invalid_argument("performer_motion: need seconds > 0 and rate_hz in (0, 1000]");
  }
  motion::MotionClip clip;
  clip.skeleton = performer_skeleton();
  clip.frame_time = 1.0 / rate_hz;
  const auto frames = static_cast<Eigen::Index>(std::llround(seconds * rate_hz));
  clip.channels.setZero(std::max<Eigen::Index>(frames, 1), clip.skeleton.channel_count());
  const motion::Skeleton& s = clip.skeleton;
  auto set = [&](Eigen::Index t, const char* joint, double z, double y, double x) {
    const int j = s.find(joint);
    const int c = s.joint(j).first_channel + (j == 0 ? 3 : 0);
    clip.channels(t, c) = z;
    clip.channels(t, c + 1) = y;
    clip.channels(t, c + 2) = x;
  };
  auto smooth = [](double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3 - 2 * x);
  };
  // A bump rising over [a, b] and falling over [c, d].
  auto bump = [&](double s_, double a, double b_, double c, double d_) {
    return smooth((s_ - a) / (b_ - a)) * (1.0 - smooth((s_ - c) / (d_ - c)));
  };
  double radius = 0.8;                    // m
  const double omega = 2 * kPi / 12.0;    // one lap of the circle in 12 s
  double gait = 1.6;                      // strides per second per leg
  double start_s = 0.0, direction = 1.0;  // where in the cycle the clip starts; +1 = the
  if (seed != 1) {                        // reference's counter-clockwise lap (seen from +Y)
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    start_s = 12.0 * u(rng);
    direction = u(rng) < 0.5 ? -1.0 : 1.0;
    radius = 0.6 + 0.4 * u(rng);
    gait = 1.4 + 0.4 * u(rng);
  }
  for (Eigen::Index t = 0; t < clip.channels.rows(); ++t) {
    const double time = start_s + static_cast<double>(t) / rate_hz;
    // Jump event: the last 1.3 s of every 4 s cycle.
    const double cycle = std::fmod(time, 4.0);
    const double js = (cycle - 2.7) / 1.3;  // < 0 outside the jump
    const double crouch =
        js < 0 ? 0.0 : bump(js, 0.0, 0.18, 0.2, 0.32) + bump(js, 0.68, 0.76, 0.8, 1.0);
    const double fu = (js - 0.3) / 0.38;                                 // flight phase in [0, 1]
    const double flight = (fu > 0 && fu < 1) ? 4 * fu * (1 - fu) : 0.0;  // ballistic height
    // Limbs move smoothly through the jump (no velocity jump at take-off).
    const double tuck = js < 0 ? 0.0 : bump(js, 0.3, 0.45, 0.55, 0.68);
    const double reach = js < 0 ? 0.0 : bump(js, 0.15, 0.45, 0.6, 0.95);
    // Walking fades out before the take-off and back in after the landing.
    const double w = 1.0 - bump(cycle, 2.3, 2.7, 3.85, 4.0);
    const double ph = 2 * kPi * gait * time;
    // Root: around the circle, bobbing with the gait; the jump adds crouch and flight.
    const double x = radius * std::sin(direction * omega * time);
    const double z = radius * (std::cos(direction * omega * time) - 1.0);
    const double y = 0.02 * w * std::cos(2 * ph) - 0.16 * crouch + 0.35 * flight;
    clip.channels(t, 0) = x;
    clip.channels(t, 1) = y;
    clip.channels(t, 2) = z;
    const double yaw = direction * (90.0 + omega * time * 180.0 / kPi);  // facing the walk
    set(t, "Hips", 3.0 * w * std::sin(ph), yaw, 8.0 * crouch);
    // Legs: hip flexion (negative X rotation swings the thigh forward), knee bends back.
    const double swing = 28.0 * w * std::sin(ph);
    for (int side = 0; side < 2; ++side) {
      const double sgn = side == 0 ? 1.0 : -1.0;
      const char* up = side == 0 ? "LeftUpLeg" : "RightUpLeg";
      const char* leg = side == 0 ? "LeftLeg" : "RightLeg";
      const char* foot = side == 0 ? "LeftFoot" : "RightFoot";
      // In the crouch the knee bends twice the hip flexion so the feet stay on the floor while
      // the hips drop 0.16 m (2 * 0.405 * (1 - cos 37 deg)).
      const double hip = -sgn * swing - 37.0 * crouch - 35.0 * tuck;
      const double knee = 35.0 * w * std::max(0.0, std::sin(ph * sgn + kPi / 2 * sgn)) +
                          73.0 * crouch + 60.0 * tuck;
      set(t, up, 0, 0, hip);
      set(t, leg, 0, 0, knee);
      set(t, foot, 0, 0, -(0.5 + 0.5 * crouch) * (hip + knee) + 10.0 * tuck);
    }
    // Trunk: lean into the crouch, twist against the gait, head counter-nods.
    set(t, "LowerBack", 0, -6.0 * w * std::sin(ph), 12.0 * crouch);
    set(t, "Spine", 2.0 * w * std::sin(ph), -4.0 * w * std::sin(ph), 10.0 * crouch - 5 * reach);
    set(t, "Spine1", 0, 0, 5.0 * crouch);
    set(t, "Neck1", 0, 0, -10.0 * crouch + 5.0 * w * std::sin(2 * ph));
    set(t, "Head", 0, 8.0 * std::sin(2 * kPi * 0.3 * time), -8.0 * crouch);
    // Arms: relaxed at the sides (-Z rotation lowers the left arm), swinging against the legs;
    // wound back in the crouch and thrown up in flight.
    const double up_amount = 100.0 * reach - 15.0 * crouch;
    const double back = -35.0 * crouch;
    set(t, "LeftArm", -65.0 + up_amount, 30.0 * w * std::sin(ph) - back, 0);
    set(t, "RightArm", 65.0 - up_amount, 30.0 * w * std::sin(ph) + back, 0);
    set(t, "LeftForeArm", 0, -25.0 - 15.0 * w * (1 + std::sin(ph)), 0);
    set(t, "RightForeArm", 0, 25.0 + 15.0 * w * (1 - std::sin(ph)), 0);
    set(t, "LeftHand", 10.0 * std::sin(ph), 0, 0);
    set(t, "RightHand", -10.0 * std::sin(ph), 0, 0);
  }
  return clip;
}

}  // namespace toonstage::sim
