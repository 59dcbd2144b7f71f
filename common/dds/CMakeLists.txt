# cstr_dds: RAII owners for Fast DDS entities, topic traits, QoS profile loading, security
# settings. The only place besides the generated types that includes Fast DDS headers.
find_package(spdlog REQUIRED)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)  # a certificate's CN (certificateCommonName)
add_library(cstr_dds SHARED src/certificate.cpp src/endpoint.cpp src/participant.cpp src/qos.cpp src/writer_directory.cpp
  src/matched_peers.cpp)
target_include_directories(cstr_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cstr_dds PUBLIC cstr_msgs cstr_core spdlog::spdlog PRIVATE OpenSSL::Crypto cstr_warnings)

# The QoS profiles at run time: build/share/cstr/qos in the build tree, <prefix>/share/cstr/qos
# installed; found from the executable's path (cstr/dds/data_dir.hpp). Copied on every build so an
# edited profile is what the next run loads.
add_custom_target(cstr_share_qos ALL
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_SOURCE_DIR}/deploy/qos ${CSTR_SHARE_DIR}/qos
  COMMENT "QoS profiles -> ${CSTR_SHARE_DIR}/qos")
add_dependencies(cstr_dds cstr_share_qos)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/deploy/qos/ DESTINATION ${CMAKE_INSTALL_DATADIR}/cstr/qos)
