# cstr_field_io: field backends over libmodbus (ModbusFieldIo) and its RAII owners; shared by
# cstr-vplc, cstr-field-bench and the field I/O tests.
add_library(cstr_field_io SHARED modbus_context.cpp modbus_raw.cpp modbus_field_io.cpp field_tool.cpp)
target_include_directories(cstr_field_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cstr_field_io PUBLIC cstr_core cstr_tooling PkgConfig::MODBUS PRIVATE cstr_warnings)

# Benchmark (scripts/bench_field_io.sh, docs/field_io.md "Timing"); not a test, not installed.
add_executable(cstr-field-bench field_bench.cpp)
target_link_libraries(cstr-field-bench PRIVATE cstr_field_io cstr_tooling cstr_warnings)
