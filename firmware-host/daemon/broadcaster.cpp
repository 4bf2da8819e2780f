#include "firmware-host/daemon/broadcaster.hpp"

#include <algorithm>

namespace toonstage::host {

Broadcaster::Subscription::~Subscription() {
  if (owner_) owner_->unsubscribe(q_.get());
}

Broadcaster::Broadcaster(std::size_t max_clients, std::size_t client_buffer)
    : max_clients_(max_clients), client_buffer_(client_buffer == 0 ? 1 : client_buffer) {}

Broadcaster::~Broadcaster() {
  close_all();
}

std::unique_ptr<Broadcaster::Subscription> Broadcaster::subscribe(bool replay_latest) {
  std::lock_guard lock(mutex_);
  if (closed_ || clients_.size() >= max_clients_) {
    ++rejected_;
    return nullptr;
  }
  auto q = std::make_shared<ClientQueue>(client_buffer_);
  if (replay_latest && latest_) q->push(latest_);
  clients_.push_back(q);
  return std::make_unique<Subscription>(this, std::move(q));
}

void Broadcaster::publish(Message m) {
  std::lock_guard lock(mutex_);
  if (closed_) return;
  latest_ = m;
  ++published_;
  for (auto& c : clients_) c->push(m);
}

void Broadcaster::close_all() {
  std::lock_guard lock(mutex_);
  closed_ = true;
  for (auto& c : clients_) c->close();
}

void Broadcaster::unsubscribe(ClientQueue* q) {
  std::lock_guard lock(mutex_);
  auto it = std::find_if(clients_.begin(), clients_.end(),
                         [&](const std::shared_ptr<ClientQueue>& c) { return c.get() == q; });
  if (it != clients_.end()) {
    retired_drops_ += (*it)->counters().dropped;
    clients_.erase(it);
  }
}

std::size_t Broadcaster::clients() const {
  std::lock_guard lock(mutex_);
  return clients_.size();
}
std::uint64_t Broadcaster::published() const {
  std::lock_guard lock(mutex_);
  return published_;
}
std::uint64_t Broadcaster::client_drops() const {
  std::lock_guard lock(mutex_);
  std::uint64_t d = retired_drops_;
  for (const auto& c : clients_) d += c->counters().dropped;
  return d;
}
std::uint64_t Broadcaster::rejected() const {
  std::lock_guard lock(mutex_);
  return rejected_;
}

}  // namespace toonstage::host
