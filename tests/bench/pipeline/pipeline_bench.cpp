// The pipeline harness: the simulated stage through the real pipeline for a fixed number of
// frames, as fast as possible and in real time, with per-stage p50/p99, added latency, CPU use
// and peak RSS as counters. Baseline: the pose path alone (no surface/render branch).
//
//   build-daemon/tests/bench/pipeline/toonstage_pipeline_bench
//       --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <thread>

#include "core/common/log.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/pipeline.hpp"

using namespace toonstage;
using namespace toonstage::host;

namespace {

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

void run(benchmark::State& state, bool realtime, bool render) {
  log::set_levels("warn");
  const std::int64_t frames = state.range(0);
  DaemonConfig config = default_config();  // the nominal stage: 120 Hz, 720p toon at 30 fps
  for (auto _ : state) {
    ParamsStore params(config.params);
    PipelineOptions o;
    o.realtime = realtime;
    o.max_frames = frames;
    o.render = render;
    Pipeline p(config, &params, o);
    const Status s = p.start();  // builds the performer and warms the renderer (untimed below)
    if (!s) {
      state.SkipWithError(s.message().c_str());
      return;
    }
    const double c0 = cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    while (!p.finished()) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double cpu = cpu_seconds() - c0;
    state.SetIterationTime(wall);
    state.counters["poses_per_s"] = static_cast<double>(p.poses_out()) / wall;
    state.counters["toon_fps"] = static_cast<double>(p.toon_frames_out()) / wall;
    state.counters["cpu_cores"] = cpu / wall;
    state.counters["drops"] = static_cast<double>(p.total_drops());
    for (const char* n : {"solve", "stylize", "pose_out", "surface", "render", "encode"}) {
      if (!render &&
          (std::string(n) == "surface" || std::string(n) == "render" || std::string(n) == "encode"))
        continue;
      const auto sm = p.stage_summary(n);
      state.counters[std::string(n) + "_p50_ms"] = sm.p50_ms;
      state.counters[std::string(n) + "_p99_ms"] = sm.p99_ms;
    }
    const auto added = p.stage_summary("added_latency");
    state.counters["added_p50_ms"] = added.p50_ms;
    state.counters["added_p99_ms"] = added.p99_ms;
    p.stop();
  }
  state.counters["peak_rss_mb"] = peak_rss_mb();
}

void BM_PoseOnly_FastAsPossible(benchmark::State& s) {
  run(s, false, false);
}
void BM_Stage_FastAsPossible(benchmark::State& s) {
  run(s, false, true);
}
void BM_PoseOnly_Realtime(benchmark::State& s) {
  run(s, true, false);
}
void BM_Stage_Realtime(benchmark::State& s) {
  run(s, true, true);
}

}  // namespace

BENCHMARK(BM_PoseOnly_FastAsPossible)
    ->Arg(2400)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_Stage_FastAsPossible)
    ->Arg(2400)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_PoseOnly_Realtime)
    ->Arg(600)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(BM_Stage_Realtime)
    ->Arg(1200)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK_MAIN();
