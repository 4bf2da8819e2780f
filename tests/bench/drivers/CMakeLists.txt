toonstage_benchmark(toonstage_drivers_bench
  SOURCES drivers_bench.cpp
  DEPS toonstage_drivers_markers toonstage_core_stage)
