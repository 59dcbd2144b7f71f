add_executable(cstr-plant main.cpp plant_service.cpp latency_recorder.cpp)
target_link_libraries(cstr-plant PRIVATE cstr_dds cstr_tooling cstr_warnings)
