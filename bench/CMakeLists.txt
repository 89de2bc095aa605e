# Benchmarks: every bench_<layer>_*.c is an executable in build/bin (run by `make bench`),
# linked against its layer's library (hsusim_layer_programs, tests/CMakeLists.txt).
hsusim_layer_programs(bench benches)
