# The end-to-end latency harness (issue 9): attaches to a running toonstaged with a test event
# in its simulated performer and measures capture-to-output delays; scripts/latency.sh drives it.
# A plain executable (not Google Benchmark): it measures another process over wall time.
toonstage_executable(toonstage_latency
  SOURCES latency_harness.cpp
  DEPS CLI11::CLI11 nlohmann_json::nlohmann_json PkgConfig::HTTPLIB opencv_core opencv_imgcodecs
       opencv_imgproc Threads::Threads toonstage_core_common)
