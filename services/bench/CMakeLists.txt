# Benchmark tools (scripts/bench_*.sh, docs/performance.md); not tests, not installed.
# The raw Fast DDS latency baseline: same wire types and QoS profiles as the services.
add_executable(cstr-bench-pingpong pingpong.cpp)
target_link_libraries(cstr-bench-pingpong PRIVATE cstr_dds CLI11::CLI11 cstr_warnings)

# LD_PRELOAD allocation counter for the "no heap allocation per sample" check.
add_library(cstr_alloc_count SHARED alloc_count.cpp)
target_link_libraries(cstr_alloc_count PRIVATE ${CMAKE_DL_LIBS} cstr_warnings)

# Wake-up latency of a periodic thread under load, with the services' scheduling options.
add_executable(cstr-wakeup-probe wakeup_probe.cpp)
target_link_libraries(cstr-wakeup-probe PRIVATE cstr_tooling cstr_warnings)

# Per-sample compute time of the control laws (docs/mpc.md): pure core, timed around update().
add_executable(cstr-bench-control-timing control_timing.cpp)
target_link_libraries(cstr-bench-control-timing PRIVATE cstr_core cstr_tooling cstr_warnings)
