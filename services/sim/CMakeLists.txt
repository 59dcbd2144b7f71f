add_executable(cstr-sim main.cpp report.cpp derivation.cpp benchmark.cpp economic.cpp)
target_link_libraries(cstr-sim PRIVATE cstr_tooling cstr_warnings)
