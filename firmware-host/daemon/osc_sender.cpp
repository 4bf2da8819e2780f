#include "firmware-host/daemon/osc_sender.hpp"

#include <lo/lo.h>

namespace toonstage::host {

struct OscSender::Impl {
  lo_address address = nullptr;
  std::string frame_path, stamps_path;
  std::vector<std::string> position_paths, rotation_paths;
  ~Impl() {
    if (address) lo_address_free(address);
  }
};

OscSender::OscSender() : impl_(std::make_unique<Impl>()) {}
OscSender::~OscSender() = default;

bool OscSender::is_open() const {
  return open_.load(std::memory_order_acquire);
}

Status OscSender::open(const std::string& host, int port, const std::string& prefix,
                       const std::vector<std::string>& joint_names) {
  const std::string port_text = std::to_string(port);
  lo_address a = lo_address_new_with_proto(LO_UDP, host.c_str(), port_text.c_str());
  if (!a) return {Status::Code::kInvalidArgument, "OSC: cannot resolve " + host + ":" + port_text};
  if (open_.load(std::memory_order_acquire)) {
    lo_address_free(a);
    return {Status::Code::kBusy, "OSC: already open"};
  }
  impl_->address = a;
  impl_->frame_path = prefix + "/frame";
  impl_->stamps_path = prefix + "/stamps";
  impl_->position_paths.clear();
  impl_->rotation_paths.clear();
  for (const auto& n : joint_names) {
    impl_->position_paths.push_back(prefix + "/joint/" + n + "/position");
    impl_->rotation_paths.push_back(prefix + "/joint/" + n + "/rotation");
  }
  open_.store(true, std::memory_order_release);
  return Status::ok();
}

bool OscSender::send(const OscPose& pose) {
  if (!open_.load(std::memory_order_acquire) || !pose.positions) return false;
  lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
  if (!b) {
    ++errors_;
    return false;
  }
  // Messages are owned by the bundle once added (freed with lo_bundle_free_recursive).
  lo_message m = lo_message_new();
  lo_message_add_int64(m, static_cast<int64_t>(pose.frame));
  lo_message_add_int64(m, pose.stamps.capture);
  lo_message_add_double(m, pose.lookahead_s);
  lo_bundle_add_message(b, impl_->frame_path.c_str(), m);

  m = lo_message_new();
  const stage::Stamps& s = pose.stamps;
  for (stage::Nanos v : {s.capture, s.receipt, s.synchronised, s.filtered, s.solved, s.rendered,
                         s.encoded, s.sent}) {
    lo_message_add_int64(m, v);
  }
  lo_bundle_add_message(b, impl_->stamps_path.c_str(), m);

  const Eigen::MatrixX3d& P = *pose.positions;
  const auto joints = std::min<Eigen::Index>(P.rows(), impl_->position_paths.size());
  for (Eigen::Index j = 0; j < joints; ++j) {
    m = lo_message_new();
    lo_message_add_float(m, static_cast<float>(P(j, 0)));
    lo_message_add_float(m, static_cast<float>(P(j, 1)));
    lo_message_add_float(m, static_cast<float>(P(j, 2)));
    lo_bundle_add_message(b, impl_->position_paths[static_cast<std::size_t>(j)].c_str(), m);
    if (pose.rotations && pose.rotations->rows() > j) {
      m = lo_message_new();
      for (int k = 0; k < 4; ++k)
        lo_message_add_float(m, static_cast<float>((*pose.rotations)(j, k)));
      lo_bundle_add_message(b, impl_->rotation_paths[static_cast<std::size_t>(j)].c_str(), m);
    }
  }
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
