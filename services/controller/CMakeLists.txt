# cstr_controller: the controller service, linked once (by cstr-controller); main.cpp only parses
# and maps errors.
add_library(cstr_controller STATIC controller_service.cpp)
target_include_directories(cstr_controller PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_controller PUBLIC cstr_dds cstr_tooling PRIVATE cstr_warnings)
add_executable(cstr-controller main.cpp)
target_link_libraries(cstr-controller PRIVATE cstr_controller cstr_warnings)
