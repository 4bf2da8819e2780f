#include "firmware-host/daemon/pose_output_stage.hpp"

#include <cstdio>

#include "firmware-host/daemon/monitor_server.hpp"
#include "firmware-host/daemon/osc_sender.hpp"
#include "firmware-host/daemon/recorder.hpp"
#include "firmware-host/daemon/vmc_sender.hpp"

namespace toonstage::host {

void write_pose_json(std::string& json, const PipelineFrame& f, const PoseJoints& joints) {
  char buf[96];
  json.clear();
  json += "{\"frame\":";
  json += std::to_string(f.index);
  json += ",\"lookahead_ms\":";
  std::snprintf(buf, sizeof buf, "%.3f", f.lookahead_s * 1e3);
  json += buf;
  const auto& s = f.stamps;
  std::snprintf(buf, sizeof buf, ",\"stamps\":{\"capture\":%lld",
                static_cast<long long>(s.capture));
  json += buf;
  const std::pair<const char*, stage::Nanos> st[] = {{"receipt", s.receipt},
                                                     {"synchronised", s.synchronised},
                                                     {"filtered", s.filtered},
                                                     {"solved", s.solved},
                                                     {"sent", s.sent}};
  for (const auto& [k, v] : st) {
    std::snprintf(buf, sizeof buf, ",\"%s\":%lld", k, static_cast<long long>(v));
    json += buf;
  }
  const auto& p = f.stylized.stretched;
  json += "},\"joints\":[";
  for (std::size_t k = 0; k < joints.joints.size(); ++k) {
    const int j = joints.joints[k];
    std::snprintf(buf, sizeof buf, "%s[%.7g,%.7g,%.7g]", k ? "," : "", p(j, 0), p(j, 1), p(j, 2));
    json += buf;
  }
  json += "],\"rotations\":[";
  for (std::size_t k = 0; k < joints.joints.size(); ++k) {
    const auto& q = f.stylized.rotations[static_cast<std::size_t>(joints.joints[k])];
    std::snprintf(buf, sizeof buf, "%s[%.6f,%.6f,%.6f,%.6f]", k ? "," : "", q.w(), q.x(), q.y(),
                  q.z());
    json += buf;
  }
  json += "]}";
}

PoseOutputStage::PoseOutputStage(const motion::Skeleton& skeleton, double metres_per_unit,
                                 PoseOutputs outputs, PoseLatency latency)
    : skeleton_(skeleton),
      metres_per_unit_(metres_per_unit),
      out_(outputs),
      latency_(latency),
      joints_(pose_joints(skeleton)) {
  const auto n = static_cast<Eigen::Index>(joints_.joints.size());
  positions_m_.resize(n, 3);
  rotations_.resize(n, 4);
}

void PoseOutputStage::push(FramePtr fp, const Emit& emit) {
  PipelineFrame& f = *fp;
  const stage::Nanos t0 = stage::monotonic_now_ns();
  f.stamps.sent = t0;
  if (MonitorServer* monitor =
          out_.monitor ? out_.monitor->load(std::memory_order_acquire) : nullptr) {
    write_pose_json(json_, f, joints_);
    // Timed from the marker packet that released the pose: "packet in -> pose JSON out".
    monitor->publish_event("pose", json_, f.released_by_receipt);
  }
  const bool osc = out_.osc && out_.osc->is_open();
  const bool vmc = out_.vmc && out_.vmc->is_open();
  if (osc || vmc) {
    // Global rotations of the filtered pose and the stretched positions in metres.
    const auto& L = f.stylized.rotations;
    global_.resize(L.size());
    for (int j = 0; j < skeleton_.size(); ++j) {
      const int p = skeleton_.joint(j).parent;
      const auto ju = static_cast<std::size_t>(j);
      global_[ju] = p < 0 ? L[ju] : global_[static_cast<std::size_t>(p)] * L[ju];
    }
    for (std::size_t k = 0; k < joints_.joints.size(); ++k) {
      const int j = joints_.joints[k];
      const auto r = static_cast<Eigen::Index>(k);
      positions_m_.row(r) = f.stylized.stretched.row(j) * metres_per_unit_;
      const Eigen::Quaterniond& q = global_[static_cast<std::size_t>(j)];
      rotations_.row(r) << q.w(), q.x(), q.y(), q.z();
    }
  }
  if (osc) {
    OscPose op;
    op.frame = f.index;
    op.lookahead_s = f.lookahead_s;
    op.stamps = f.stamps;
    op.positions = &positions_m_;
    op.rotations = &rotations_;
    if (!out_.osc->send(op)) osc_errors_.fetch_add(1, std::memory_order_relaxed);
  }
  if (vmc) {
    VmcPose vp;
    vp.positions = &positions_m_;
    vp.rotations = &rotations_;
    if (!out_.vmc->send(vp)) vmc_errors_.fetch_add(1, std::memory_order_relaxed);
  }
  if (out_.recorder && out_.recorder->recording()) {
    auto r = std::make_shared<RecordItem>();
    r->type = RecordType::kPose;
    r->index = f.index;
    r->capture_ns = f.stamps.capture;
    r->channels = std::move(f.take_channels);
    out_.recorder->submit(std::move(r));
    if (f.markers && !f.markers->markers.empty()) {
      auto m = std::make_shared<RecordItem>();
      m->type = RecordType::kMarkers;
      m->index = f.index;  // the pose's frame: the C3D frame of the same BVH frame
      m->capture_ns = f.stamps.capture;
      m->markers = f.markers;
      out_.recorder->submit(std::move(m));
    }
  }
  latency_.capture_to_sent->add(t0 - f.stamps.capture);
  latency_.added->add(t0 - f.stamps.capture - static_cast<stage::Nanos>(f.lookahead_s * 1e9));
  if (f.released_by_receipt > 0) latency_.receipt_added->add(t0 - f.released_by_receipt);
  emit(std::move(fp));
}

}  // namespace toonstage::host
