toonstage_benchmark(toonstage_pipeline_bench
  SOURCES pipeline_bench.cpp
  DEPS toonstage_host)
