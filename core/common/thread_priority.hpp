#pragma once
// Best-effort work (the toon render, colour projection, simulated devices) runs at a lower
// scheduling priority than the real-time path (driver receive loops, sync, the pose stages), so
// on a loaded 2-core box the renderer loses CPU before a marker packet or a sync edge does.
// Raising niceness needs no privilege. Threads a thread creates afterwards inherit it (Mesa's
// llvmpipe rasteriser threads, created with the EGL context).
namespace toonstage {

// Sets the calling thread's nice value (Linux: per thread). Returns false when refused.
bool set_thread_niceness(int nice);

// The niceness of best-effort threads.
inline constexpr int kBestEffortNiceness = 10;

}  // namespace toonstage
