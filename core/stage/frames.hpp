#pragma once
// The timestamped samples that flow from the drivers into the pipeline, and the stage frame the
// synchroniser assembles from them. Pure data: drivers fill them, core consumes them.
//
// Clocks: every *_ns field named host_* is CLOCK_MONOTONIC nanoseconds on the stage box. Device
// timestamps stay in the device's own clock and unit until the synchroniser maps them.
#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace toonstage::stage {

using Nanos = std::int64_t;

// CLOCK_MONOTONIC now, in nanoseconds.
Nanos monotonic_now_ns();

struct Marker {
  std::uint32_t id = 0;               // stable marker id (index into the marker set's labels)
  Eigen::Vector3f position{0, 0, 0};  // stage units (metres unless the source says otherwise)
  float residual = 0.0f;              // reconstruction residual; < 0 means invalid/occluded
  bool valid() const { return residual >= 0.0f; }
};

struct MarkerFrame {
  std::string source;                          // device id, e.g. "hub0" or a file name
  std::uint64_t sequence = 0;                  // device frame counter
  std::int64_t device_time_us = 0;             // device timestamp (hub clock, microseconds)
  Nanos host_receipt_ns = 0;                   // host arrival time
  std::optional<std::uint64_t> trigger_count;  // the sync pulse this frame was exposed on
  std::vector<Marker> markers;
  // A skeletal source (BVH playback) delivers a pose instead of markers: one frame of channel
  // values of the source's skeleton (drivers::MarkerSource::skeletal()), in its units.
  std::vector<double> pose;
};

enum class PixelFormat { kGray8, kBgr8, kYuyv, kMjpeg };

struct CameraFrame {
  std::string camera;               // camera id
  std::uint64_t sequence = 0;       // device frame counter / V4L2 sequence
  std::int64_t device_time_ns = 0;  // device exposure timestamp (device clock)
  Nanos host_receipt_ns = 0;
  std::optional<std::uint64_t> trigger_count;
  cv::Mat image;  // decoded: CV_8UC3 (BGR) or CV_8UC1
};

struct SyncPulse {
  std::string line;         // e.g. "gpiochip0:17" or "sim"
  std::uint64_t count = 0;  // pulse counter since start
  Nanos edge_time_ns = 0;   // edge time (kernel timestamp where available)
  Nanos host_receipt_ns = 0;
  bool rising = true;
};

// The stage stamps a sample goes through (issue: latency you can see). All CLOCK_MONOTONIC ns;
// 0 = not reached.
struct Stamps {
  Nanos capture = 0;  // device capture time mapped to the host clock
  Nanos receipt = 0;  // host receipt
  Nanos synchronised = 0;
  Nanos filtered = 0;
  Nanos solved = 0;
  Nanos rendered = 0;
  Nanos encoded = 0;
  Nanos sent = 0;
};

// One synchronised instant of the stage: a marker frame and whichever camera frames matched it.
struct StageFrame {
  std::uint64_t index = 0;    // stage frame counter
  Nanos capture_time_ns = 0;  // in the host clock
  std::shared_ptr<const MarkerFrame> markers;
  std::vector<std::shared_ptr<const CameraFrame>> cameras;  // one slot per camera; null = none
  Stamps stamps;
};

}  // namespace toonstage::stage
