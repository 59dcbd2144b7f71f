# cstr-hmi: the operator's web page and JSON API (docs/hmi.md).
# HTTP(S): Boost.Beast over Asio (header-only, Debian's libboost-dev) with OpenSSL; civetweb gave
# every connection a thread and its TLS crashed with OpenSSL 3 (docs/hmi.md, "The HTTP layer").
find_package(Boost 1.74 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)

# The HTTP decisions, the user table, the trend and the historian review: pure, unit-tested (tests/hmi).
add_library(cstr_hmi_core STATIC api.cpp admission.cpp users.cpp trend.cpp history.cpp)
target_include_directories(cstr_hmi_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_hmi_core PUBLIC cstr_core cstr_dds nlohmann_json::nlohmann_json PRIVATE cstr_historian_store OpenSSL::Crypto cstr_warnings)

# cstr_hmi: the service (DDS side and HTTP server), linked once (by cstr-hmi); main.cpp only
# parses and maps errors.
add_library(cstr_hmi STATIC hmi_service.cpp http_server.cpp)
target_include_directories(cstr_hmi PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_hmi PUBLIC cstr_hmi_core cstr_supervisor_client cstr_dds cstr_tooling
                      PRIVATE Boost::headers OpenSSL::SSL OpenSSL::Crypto Threads::Threads cstr_warnings)
# Asio's scheduler trips GCC 12's -Wnull-dereference in its own templates (not our code).
set_source_files_properties(http_server.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
add_executable(cstr-hmi main.cpp)
target_link_libraries(cstr-hmi PRIVATE cstr_hmi cstr_warnings)
# The page's files at run time: share/cstr/web beside bin/ (cstr/dds/data_dir.hpp), unless
# --web-root says otherwise. Copied on every build (what changed), with uPlot once npm ci ran.
add_custom_target(cstr_share_web ALL
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/web -DDST=${CSTR_SHARE_DIR}/web
          -P ${CMAKE_SOURCE_DIR}/cmake/CopyWebRoot.cmake
  COMMENT "HMI page -> ${CSTR_SHARE_DIR}/web")
add_dependencies(cstr-hmi cstr_share_web)
install(FILES web/app.js web/favicon.svg web/index.html web/style.css DESTINATION ${CMAKE_INSTALL_DATADIR}/cstr/web)
install(DIRECTORY web/node_modules/uplot/dist DESTINATION ${CMAKE_INSTALL_DATADIR}/cstr/web/node_modules/uplot OPTIONAL)
