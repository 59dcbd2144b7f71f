# The supervisor's request/reply client, shared by cstrctl and cstr-hmi.
add_library(cstr_supervisor_client STATIC client.cpp)
target_include_directories(cstr_supervisor_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_supervisor_client PUBLIC cstr_dds PRIVATE cstr_warnings)
set_target_properties(cstr_supervisor_client PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(cstrctl main.cpp output.cpp watch.cpp watch_view.cpp)
target_link_libraries(cstrctl PRIVATE cstr_supervisor_client cstr_dds cstr_tooling cstr_warnings)
