# cstr_dds: RAII owners for Fast DDS entities, topic traits, QoS profile loading, security
# settings. The only place besides the generated types that includes Fast DDS headers.
find_package(spdlog REQUIRED)
add_library(cstr_dds SHARED src/participant.cpp src/qos.cpp src/writer_directory.cpp)
target_include_directories(cstr_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cstr_dds PUBLIC cstr_msgs cstr_core spdlog::spdlog PRIVATE cstr_warnings)
target_compile_definitions(cstr_dds PRIVATE CSTR_SOURCE_QOS_FILE="${CMAKE_SOURCE_DIR}/deploy/qos/cstr_qos.xml")
