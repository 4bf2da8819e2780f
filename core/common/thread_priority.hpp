#pragma once
// Scheduling hints for the daemon's threads, all best-effort and unprivileged.
//
// Best-effort work (the toon render, colour projection, simulated devices) runs at a lower
// priority than the real-time path (driver receive loops, sync, the pose stages), so on a loaded
// 2-core box the renderer loses CPU before a marker packet or a sync edge does. Raising niceness
// needs no privilege. Threads a thread creates afterwards inherit it (Mesa's llvmpipe rasteriser
// threads, created with the EGL context).
//
// The threads a pose passes through (the hub's receive loop, the pose thread, the SSE writer)
// ask for real-time scheduling: SCHED_FIFO at a low priority preempts every normal thread at once
// when a packet arrives. On the 2-core VM this took the pose path's p99 from ~2.5 ms to ~0.5 ms
// (docs/performance.md, Latency); a nice value or a scheduler slice hint did not (a woken thread
// still waited for a renderer's slice to end). It needs CAP_SYS_NICE or RLIMIT_RTPRIO
// (systemd: LimitRTPRIO=, set in systemd/toonstaged.service); when refused, the thread asks for a
// short slice instead (Linux >= 6.12, EEVDF custom slices; unprivileged), and the daemon says so.
// SCHED_RESET_ON_FORK keeps children (and a fork for a helper) out of it, and the kernel's RT
// throttling (sched_rt_runtime_us) bounds what a runaway real-time thread can take.
#include <chrono>

namespace toonstage {

// Sets the calling thread's nice value (Linux: per thread). Returns false when refused.
bool set_thread_niceness(int nice);

// The niceness of best-effort threads.
inline constexpr int kBestEffortNiceness = 10;

// Requests a scheduler slice for the calling thread (SCHED_OTHER, sched_setattr's
// sched_runtime). Returns false when the kernel refuses it (then nothing changed).
bool request_thread_slice(std::chrono::nanoseconds slice);

// The slice of the latency-critical threads: the shortest the kernel accepts is 0.1 ms.
inline constexpr std::chrono::nanoseconds kLatencyCriticalSlice{100'000};

// How a latency-critical thread ended up being scheduled.
enum class LatencyScheduling { kRealtime, kShortSlice, kNormal };

// Makes the calling thread latency-critical: SCHED_FIFO at `realtime_priority` (1-99; 0 skips
// it), else a short slice (kLatencyCriticalSlice), else unchanged.
LatencyScheduling make_thread_latency_critical(int realtime_priority);

// Back to SCHED_OTHER with the default slice (a pool thread that served a latency-critical
// stream and goes back to the pool).
void make_thread_normal();

// The real-time priority the process's latency-critical threads use (set once at start-up by
// the daemon from its config; 0: none). Drivers read it when they start their receive threads.
void set_latency_critical_priority(int priority);
int latency_critical_priority();

}  // namespace toonstage
