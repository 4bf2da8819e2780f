# Per-frame filter and stretch-solve cost on the 31-joint CMU skeleton, each beside its baseline.
toonstage_benchmark(toonstage_skeletal_bench
  SOURCES skeletal_bench.cpp
  DEPS toonstage_core_stretch toonstage_core_filter toonstage_core_motion)
