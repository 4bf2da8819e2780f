#pragma once
// Scheduling hints for the daemon's threads, all best-effort and unprivileged.
//
// Best-effort work (the toon render, colour projection, simulated devices) runs at a lower
// priority than the real-time path (driver receive loops, sync, the pose stages), so on a loaded
// 2-core box the renderer loses CPU before a marker packet or a sync edge does. Raising niceness
// needs no privilege. Threads a thread creates afterwards inherit it (Mesa's llvmpipe rasteriser
// threads, created with the EGL context).
//
// The real-time path asks for a short scheduler slice instead: on Linux >= 6.12 (EEVDF with
// custom slices) a waking thread with a shorter slice than the running one preempts it at once,
// rather than waiting for the running thread's slice (1.4 ms here) to end. A pose that wakes
// three threads in a row on a busy 2-core VM waits for that up to three times. Older kernels
// ignore the request; nothing depends on it.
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

}  // namespace toonstage
