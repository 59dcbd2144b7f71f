add_executable(cstr-controller main.cpp controller_service.cpp)
target_link_libraries(cstr-controller PRIVATE cstr_dds cstr_tooling cstr_warnings)
