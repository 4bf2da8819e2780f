// Hub codec and synchroniser costs, each beside a baseline in the same binary:
//   BM_HubDecodeMarkers   - StreamDecoder on 120 Hz marker packets (41 markers) vs
//   BM_Crc32Baseline      - the CRC-32 alone over the same bytes (the floor of any checked decode)
//   BM_HubEncodeMarkers   - encode_frame of one packet
//   BM_SynchroniserFrame  - one marker frame + (every 4th) 4 camera frames pushed and polled vs
//   BM_ClockFitBaseline   - the marker clock fit alone
#include <benchmark/benchmark.h>

#include "core/stage/synchroniser.hpp"
#include "drivers/markers/hub/hub_protocol.hpp"

namespace {

using namespace toonstage;
namespace hub = drivers::hub;

std::vector<std::uint8_t> marker_stream(int packets) {
  std::vector<std::uint8_t> s;
  for (int k = 0; k < packets; ++k) {
    hub::MarkerPacket mp;
    mp.frame = static_cast<std::uint32_t>(k);
    mp.hub_time_us = static_cast<std::uint64_t>(k) * 8333;
    for (int m = 0; m < 41; ++m)
      mp.markers.push_back(
          {static_cast<std::uint16_t>(m), 0.01f * m, 1.0f + 0.001f * k, -0.5f, 0.0002f});
    auto f = hub::encode_frame({static_cast<std::uint16_t>(k), mp});
    s.insert(s.end(), f.begin(), f.end());
  }
  return s;
}

void BM_HubDecodeMarkers(benchmark::State& state) {
  const auto stream = marker_stream(256);
  std::size_t packets = 0;
  for (auto _ : state) {
    hub::StreamDecoder d;
    d.feed(
        stream,
        [&](hub::Packet&& p) {
          benchmark::DoNotOptimize(p);
          ++packets;
        },
        nullptr);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(packets));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * stream.size()));
}
BENCHMARK(BM_HubDecodeMarkers);

void BM_Crc32Baseline(benchmark::State& state) {
  const auto stream = marker_stream(256);
  for (auto _ : state) benchmark::DoNotOptimize(hub::crc32(stream));
  state.SetItemsProcessed(state.iterations() * 256);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * stream.size()));
}
BENCHMARK(BM_Crc32Baseline);

void BM_HubEncodeMarkers(benchmark::State& state) {
  hub::MarkerPacket mp;
  for (int m = 0; m < 41; ++m)
    mp.markers.push_back({static_cast<std::uint16_t>(m), 0.1f, 1.0f, -0.5f, 0.0f});
  for (auto _ : state) benchmark::DoNotOptimize(hub::encode_frame({1, mp}));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_HubEncodeMarkers);

constexpr stage::Nanos kMs = 1'000'000;

void BM_SynchroniserFrame(benchmark::State& state) {
  stage::SynchroniserOptions o;
  o.cameras = {"c0", "c1", "c2", "c3"};
  stage::Synchroniser sync(o);
  std::int64_t k = 0;
  auto marker = std::make_shared<stage::MarkerFrame>();
  for (auto _ : state) {
    const stage::Nanos t = 1000 * kMs + k * 8'333'333;
    auto m = std::make_shared<stage::MarkerFrame>();
    m->sequence = static_cast<std::uint64_t>(k);
    m->device_time_us = t / 1000;
    m->host_receipt_ns = t + kMs;
    sync.push_markers(std::move(m));
    if (k % 4 == 0) {
      for (const auto& name : o.cameras) {
        auto c = std::make_shared<stage::CameraFrame>();
        c->camera = name;
        c->sequence = static_cast<std::uint64_t>(k / 4);
        c->device_time_ns = t;
        c->host_receipt_ns = t + 5 * kMs;
        sync.push_camera(std::move(c));
      }
    }
    benchmark::DoNotOptimize(sync.poll(t + 10 * kMs));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SynchroniserFrame);

void BM_ClockFitBaseline(benchmark::State& state) {
  stage::ClockFit fit(512);
  std::int64_t k = 0;
  for (auto _ : state) {
    const stage::Nanos t = 1000 * kMs + k * 8'333'333;
    fit.add(t, t + kMs + (k % 7) * 1000);
    benchmark::DoNotOptimize(fit.to_host(t));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ClockFitBaseline);

}  // namespace

BENCHMARK_MAIN();
