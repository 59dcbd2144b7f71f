# cstr-hmi: the operator's web page and JSON API (docs/hmi.md).
find_package(civetweb REQUIRED)
find_package(OpenSSL REQUIRED)

# The HTTP decisions, the user table, the trend and the historian review: pure, unit-tested (tests/hmi).
add_library(cstr_hmi_core STATIC api.cpp users.cpp trend.cpp history.cpp)
target_include_directories(cstr_hmi_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_hmi_core PUBLIC cstr_core cstr_dds nlohmann_json::nlohmann_json PRIVATE cstr_historian_core OpenSSL::Crypto cstr_warnings)

add_executable(cstr-hmi main.cpp hmi_service.cpp http_server.cpp)
target_link_libraries(cstr-hmi PRIVATE cstr_hmi_core cstr_supervisor_client cstr_dds cstr_tooling civetweb::civetweb
                      cstr_warnings)
# Where the page's files are, unless --web-root says otherwise.
target_compile_definitions(cstr-hmi PRIVATE CSTR_HMI_WEB_ROOT="${CMAKE_CURRENT_SOURCE_DIR}/web")
