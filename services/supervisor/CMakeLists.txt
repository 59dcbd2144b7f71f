add_executable(cstr-supervisor main.cpp supervisor_service.cpp request_handler.cpp request.cpp loop_state.cpp)
target_link_libraries(cstr-supervisor PRIVATE cstr_dds cstr_tooling cstr_warnings)
