#include "firmware-host/daemon/params_store.hpp"

namespace toonstage::host {

bool ParamsStore::apply(const nlohmann::json& patch, std::string* error) {
  std::lock_guard lock(mutex_);
  if (!apply_json(patch, params_, error)) return false;
  version_.fetch_add(1, std::memory_order_release);
  return true;
}

void ParamsStore::replace(const LiveParams& p) {
  std::lock_guard lock(mutex_);
  const std::uint64_t v = params_.version;
  params_ = p;
  params_.version = v + 1;
  version_.fetch_add(1, std::memory_order_release);
}

}  // namespace toonstage::host
