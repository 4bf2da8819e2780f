#pragma once
// Fan-out of encoded messages (MJPEG frames, SSE events) to streaming HTTP clients. Each client
// has its own small drop-oldest queue, so publish() costs one short lock per client and never
// waits for a network write: a slow or vanished browser only loses its own oldest frames.
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "firmware-host/daemon/bounded_queue.hpp"

namespace toonstage::host {

// The bytes to write, and the instant the latency of writing them is counted from (0: not timed;
// e.g. the host receipt of the marker packet a pose event answers).
struct OutMessage {
  std::string bytes;
  std::int64_t origin_ns = 0;  // CLOCK_MONOTONIC
};
using Message = std::shared_ptr<const OutMessage>;

class Broadcaster {
 public:
  using ClientQueue = BoundedQueue<Message>;

  // A subscription; unsubscribes when destroyed.
  class Subscription {
   public:
    Subscription(Broadcaster* owner, std::shared_ptr<ClientQueue> q)
        : owner_(owner), q_(std::move(q)) {}
    ~Subscription();
    Subscription(const Subscription&) = delete;
    Subscription& operator=(const Subscription&) = delete;
    ClientQueue& queue() { return *q_; }

   private:
    Broadcaster* owner_;
    std::shared_ptr<ClientQueue> q_;
  };

  // `max_clients` across this broadcaster; `client_buffer` messages per client.
  Broadcaster(std::size_t max_clients, std::size_t client_buffer);
  ~Broadcaster();

  // nullptr when the client limit is reached. The newest message (if any) is queued first, so a
  // new MJPEG viewer sees a picture at once.
  std::unique_ptr<Subscription> subscribe(bool replay_latest = true);
  void publish(Message m);
  // Wakes every client (shutdown): their queues close and they end their streams.
  void close_all();

  std::size_t clients() const;
  std::uint64_t published() const;
  std::uint64_t client_drops() const;  // messages dropped for slow clients, lifetime
  std::uint64_t rejected() const;      // subscriptions refused at the limit

 private:
  void unsubscribe(ClientQueue* q);

  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<ClientQueue>> clients_;
  std::size_t max_clients_;
  std::size_t client_buffer_;
  Message latest_;
  std::uint64_t published_ = 0;
  std::uint64_t retired_drops_ = 0;
  std::uint64_t rejected_ = 0;
  bool closed_ = false;
};

}  // namespace toonstage::host
