# cstr_plant: the plant service, linked once (by cstr-plant); main.cpp only parses and maps errors.
add_library(cstr_plant STATIC plant_service.cpp latency_recorder.cpp)
target_include_directories(cstr_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_plant PUBLIC cstr_dds cstr_tooling PRIVATE cstr_warnings)
add_executable(cstr-plant main.cpp)
target_link_libraries(cstr-plant PRIVATE cstr_plant cstr_field_io cstr_warnings)
