# cstr-vplc: the virtual PLC (docs/field_io.md); no DDS.
add_executable(cstr-vplc main.cpp virtual_plc.cpp)
target_link_libraries(cstr-vplc PRIVATE cstr_field_io cstr_tooling cstr_warnings)
