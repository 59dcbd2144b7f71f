# cstr_field_io: field backends over libmodbus (ModbusFieldIo) and its RAII owners; shared by
# cstr-vplc, cstr-field-bench and the field I/O tests.
add_library(cstr_field_io SHARED modbus_context.cpp modbus_field_io.cpp)
target_include_directories(cstr_field_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cstr_field_io PUBLIC cstr_core PkgConfig::MODBUS PRIVATE cstr_warnings)
