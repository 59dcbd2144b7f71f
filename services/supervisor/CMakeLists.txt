# cstr_supervisor: the supervisor service and its request language. Shared: cstr-supervisor and
# the request fuzzer (tests/fuzz) both link it. main.cpp only parses and maps errors.
add_library(cstr_supervisor SHARED supervisor_service.cpp request_handler.cpp request.cpp loop_state.cpp)
target_include_directories(cstr_supervisor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_supervisor PUBLIC cstr_dds cstr_tooling PRIVATE cstr_warnings)
add_executable(cstr-supervisor main.cpp)
target_link_libraries(cstr-supervisor PRIVATE cstr_supervisor cstr_warnings)
