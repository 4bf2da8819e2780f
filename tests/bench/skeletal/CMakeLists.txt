# Per-frame filter and stretch-solve cost on the 31-joint CMU skeleton, each beside its baseline.
toonstage_benchmark(toonstage_skeletal_bench
  SOURCES skeletal_bench.cpp
  DEPS toonstage_core_stretch toonstage_core_filter toonstage_core_motion)
# Live vs review filter error on the real clips (a table for docs/performance.md).
toonstage_benchmark(toonstage_filter_modes
  SOURCES filter_modes.cpp
  DEPS toonstage_core_filter toonstage_core_motion)
