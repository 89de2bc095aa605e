# Benchmarks: every bench_<layer>_*.c is an executable in build/bin (run by `make bench`),
# linked against its layer's library (hsusim_layer_programs, tests/CMakeLists.txt).
# bench_core_hsu_methods measures CVODE against ARKODE's ARKStep (libsundials-dev ships it;
# only this benchmark links it: the core integrates with CVODES alone).
hsusim_layer_programs(bench benches)
find_library(SUNDIALS_ARKODE sundials_arkode REQUIRED)
if(TARGET bench_core_hsu_methods)
  target_link_libraries(bench_core_hsu_methods PRIVATE ${SUNDIALS_ARKODE})
endif()
