#pragma once
// The live parameters shared by the API, SIGHUP and the pipeline stages. A stage reads them at
// a frame boundary: a version counter makes the check one atomic load per frame.
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>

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

 private:
  mutable std::mutex mutex_;
  LiveParams params_;
  std::atomic<std::uint64_t> version_{0};
};

}  // namespace toonstage::host
