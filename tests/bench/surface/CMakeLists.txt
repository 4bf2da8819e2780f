toonstage_benchmark(toonstage_surface_bench
  SOURCES surface_bench.cpp
  DEPS toonstage_core_surface toonstage_sim_performer)
