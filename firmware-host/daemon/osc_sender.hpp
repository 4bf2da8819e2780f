#pragma once
// Poses over OSC/UDP (liblo): one bundle per emitted frame. Address scheme (docs/configuration.md):
//   PREFIX/frame                 h h d   frame index, capture ns (CLOCK_MONOTONIC), lookahead s
//   PREFIX/stamps                h x 8   capture receipt synchronised filtered solved rendered
//                                        encoded sent (ns, 0 = not reached)
//   PREFIX/joint/NAME/position   f f f   metres
//   PREFIX/joint/NAME/rotation   f f f f global rotation quaternion w x y z (when known)
// UDP send never blocks the pipeline for long (a full socket buffer drops the datagram; counted).
#include <Eigen/Core>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/common/error.hpp"
#include "core/stage/frames.hpp"

namespace toonstage::host {

struct OscPose {
  std::uint64_t frame = 0;
  double lookahead_s = 0;
  stage::Stamps stamps;
  const Eigen::MatrixX3d* positions = nullptr;  // #J x 3
  const Eigen::MatrixX4d* rotations = nullptr;  // #J x 4 (w x y z) or null
};

class OscSender {
 public:
  OscSender();
  ~OscSender();
  // Opens the UDP destination; joint names fix the addresses (built once, not per frame). Once
  // only; it may run while another thread already calls send() (which sends nothing until the
  // destination is complete).
  Status open(const std::string& host, int port, const std::string& prefix,
              const std::vector<std::string>& joint_names);
  bool is_open() const;
  // Sends one bundle; false when the send failed (counted in errors()).
  bool send(const OscPose& pose);
  std::uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }
  std::uint64_t errors() const { return errors_.load(std::memory_order_relaxed); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> open_{false};  // published after the destination and paths are built
  std::atomic<std::uint64_t> sent_{0}, errors_{0};
};

}  // namespace toonstage::host
