#include "firmware-host/daemon/vmc_sender.hpp"

#include <lo/lo.h>

#include <Eigen/Geometry>

#include <chrono>
#include <map>

namespace toonstage::host {

std::string unity_humanoid_bone(const std::string& joint) {
  // CMU cgspeed / common BVH names; their joints at the same place as another (LHipJoint,
  // LowerBack, Neck, the finger bases) have no humanoid bone and fold into their children.
  static const std::map<std::string, std::string> kMap = {
      {"Hips", "Hips"},
      {"LeftUpLeg", "LeftUpperLeg"},
      {"RightUpLeg", "RightUpperLeg"},
      {"LeftLeg", "LeftLowerLeg"},
      {"RightLeg", "RightLowerLeg"},
      {"LeftFoot", "LeftFoot"},
      {"RightFoot", "RightFoot"},
      {"LeftToeBase", "LeftToes"},
      {"RightToeBase", "RightToes"},
      {"Spine", "Spine"},
      {"Spine1", "Chest"},
      {"Spine2", "UpperChest"},
      {"Neck1", "Neck"},
      {"Head", "Head"},
      {"LeftShoulder", "LeftShoulder"},
      {"RightShoulder", "RightShoulder"},
      {"LeftArm", "LeftUpperArm"},
      {"RightArm", "RightUpperArm"},
      {"LeftForeArm", "LeftLowerArm"},
      {"RightForeArm", "RightLowerArm"},
      {"LeftHand", "LeftHand"},
      {"RightHand", "RightHand"},
      {"LThumb", "LeftThumbProximal"},
      {"RThumb", "RightThumbProximal"},
      {"LeftHandIndex1", "LeftIndexProximal"},
      {"RightHandIndex1", "RightIndexProximal"},
  };
  std::string name = joint;
  // Mixamo: the same names after its prefix, but its Neck is the humanoid neck.
  if (name.rfind("mixamorig:", 0) == 0) {
    name = name.substr(10);
    if (name == "Neck") return "Neck";
  }
  const auto it = kMap.find(name);
  return it == kMap.end() ? std::string() : it->second;
}

struct VmcSender::Impl {
  lo_address address = nullptr;
  std::vector<std::string> bone;   // per joint: Unity bone or ""
  std::vector<int> mapped_parent;  // per joint: nearest mapped ancestor or −1
  int root = -1;
  std::chrono::steady_clock::time_point start;
  ~Impl() {
    if (address) lo_address_free(address);
  }
};

VmcSender::VmcSender() : impl_(std::make_unique<Impl>()) {}
VmcSender::~VmcSender() = default;

int VmcSender::mapped_bones() const {
  int n = 0;
  for (const auto& b : impl_->bone) n += !b.empty();
  return n;
}

Status VmcSender::open(const std::string& host, int port, const std::vector<std::string>& names,
                       const std::vector<int>& parents) {
  if (open_.load(std::memory_order_acquire)) return {Status::Code::kBusy, "VMC: already open"};
  if (names.size() != parents.size())
    return {Status::Code::kInvalidArgument, "VMC: names and parents differ in length"};
  std::vector<std::string> bone(names.size());
  std::vector<int> mapped_parent(names.size(), -1);
  int root = -1;
  // Unity accepts each humanoid bone once: the first joint of a name takes it.
  std::map<std::string, int> taken;
  for (std::size_t j = 0; j < names.size(); ++j) {
    std::string b = unity_humanoid_bone(names[j]);
    if (!b.empty() && !taken.emplace(b, static_cast<int>(j)).second) b.clear();
    bone[j] = b;
    if (b == "Hips") root = static_cast<int>(j);
    int p = parents[j];
    while (p >= 0 && bone[static_cast<std::size_t>(p)].empty())
      p = parents[static_cast<std::size_t>(p)];
    mapped_parent[j] = p;
  }
  if (root < 0)
    return {Status::Code::kInvalidArgument,
            "VMC: no joint of the skeleton maps to the humanoid Hips (names: CMU/BVH or "
            "mixamorig:*)"};
  const std::string port_text = std::to_string(port);
  lo_address a = lo_address_new_with_proto(LO_UDP, host.c_str(), port_text.c_str());
  if (!a) return {Status::Code::kInvalidArgument, "VMC: cannot resolve " + host + ":" + port_text};
  impl_->address = a;
  impl_->bone = std::move(bone);
  impl_->mapped_parent = std::move(mapped_parent);
  impl_->root = root;
  impl_->start = std::chrono::steady_clock::now();
  open_.store(true, std::memory_order_release);
  return Status::ok();
}

namespace {

// Right-handed Y-up to Unity's left-handed Y-up: mirror x.
Eigen::Vector3d to_unity(const Eigen::Vector3d& p) {
  return {-p.x(), p.y(), p.z()};
}
Eigen::Quaterniond to_unity(const Eigen::Quaterniond& q) {
  return {q.w(), q.x(), -q.y(), -q.z()};
}

void add_pose(lo_message m, const char* name, const Eigen::Vector3d& p,
              const Eigen::Quaterniond& q) {
  lo_message_add_string(m, name);
  for (int a = 0; a < 3; ++a) lo_message_add_float(m, static_cast<float>(p[a]));
  lo_message_add_float(m, static_cast<float>(q.x()));
  lo_message_add_float(m, static_cast<float>(q.y()));
  lo_message_add_float(m, static_cast<float>(q.z()));
  lo_message_add_float(m, static_cast<float>(q.w()));
}

}  // namespace

bool VmcSender::send(const VmcPose& pose) {
  if (!is_open() || !pose.positions || !pose.rotations) return false;
  const auto& P = *pose.positions;
  const auto& R = *pose.rotations;
  const auto n = static_cast<Eigen::Index>(impl_->bone.size());
  if (P.rows() < n || R.rows() < n) {
    ++errors_;
    return false;
  }
  auto rot = [&](Eigen::Index j) { return Eigen::Quaterniond(R(j, 0), R(j, 1), R(j, 2), R(j, 3)); };
  lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
  if (!b) {
    ++errors_;
    return false;
  }
  const int root = impl_->root;
  lo_message m = lo_message_new();
  add_pose(m, "root", to_unity(Eigen::Vector3d(P.row(root).transpose())), to_unity(rot(root)));
  lo_bundle_add_message(b, "/VMC/Ext/Root/Pos", m);
  for (Eigen::Index j = 0; j < n; ++j) {
    const std::string& bone = impl_->bone[static_cast<std::size_t>(j)];
    if (bone.empty()) continue;
    const int p = impl_->mapped_parent[static_cast<std::size_t>(j)];
    Eigen::Quaterniond local = rot(j);
    Eigen::Vector3d offset = P.row(j).transpose();
    if (p >= 0) {
      const Eigen::Quaterniond parent = rot(p);
      local = parent.conjugate() * rot(j);
      offset = parent.conjugate() * Eigen::Vector3d((P.row(j) - P.row(p)).transpose());
    } else {
      local = Eigen::Quaterniond::Identity();  // the root's rotation is Root/Pos's
      offset.setZero();
    }
    m = lo_message_new();
    add_pose(m, bone.c_str(), to_unity(offset), to_unity(local.normalized()));
    lo_bundle_add_message(b, "/VMC/Ext/Bone/Pos", m);
  }
  m = lo_message_new();
  lo_message_add_int32(m, 1);
  lo_bundle_add_message(b, "/VMC/Ext/OK", m);
  m = lo_message_new();
  lo_message_add_float(
      m, std::chrono::duration<float>(std::chrono::steady_clock::now() - impl_->start).count());
  lo_bundle_add_message(b, "/VMC/Ext/T", m);
  const int r = lo_send_bundle(impl_->address, b);
  lo_bundle_free_recursive(b);
  if (r < 0) {
    ++errors_;
    return false;
  }
  ++sent_;
  return true;
}

}  // namespace toonstage::host
