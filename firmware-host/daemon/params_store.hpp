#pragma once
// The live parameters shared by the API, SIGHUP and the pipeline stages. A stage reads them at
// a frame boundary: a version counter makes the check one atomic load per frame.
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>

#include <vector>

#include "core/stretch/stretch_params.hpp"
#include "firmware-host/daemon/config.hpp"

namespace toonstage::host {

class ParamsStore {
 public:
  explicit ParamsStore(LiveParams p = {}) : params_(std::move(p)) {}
  LiveParams get() const {
    std::lock_guard lock(mutex_);
    return params_;
  }
  std::uint64_t version() const { return version_.load(std::memory_order_acquire); }
  // Applies a partial JSON object of dotted keys; false with a message naming the key.
  bool apply(const nlohmann::json& patch, std::string* error);
  void replace(const LiveParams& p);

  // The operator's joint edits (paper §5; `POST /api/edits`), on top of the `stretch.edits`
  // file's; the stylize stage takes them at the next frame, as the parameters. The caller checks
  // the joint names (the store does not know the skeleton).
  std::vector<stretch::JointEdit> live_edits() const {
    std::lock_guard lock(mutex_);
    return edits_;
  }
  void add_live_edit(stretch::JointEdit e) {
    std::lock_guard lock(mutex_);
    edits_.push_back(std::move(e));
    version_.fetch_add(1, std::memory_order_acq_rel);
  }
  void clear_live_edits() {
    std::lock_guard lock(mutex_);
    edits_.clear();
    version_.fetch_add(1, std::memory_order_acq_rel);
  }

 private:
  mutable std::mutex mutex_;
  LiveParams params_;
  std::vector<stretch::JointEdit> edits_;
  std::atomic<std::uint64_t> version_{0};
};

}  // namespace toonstage::host
