# cstr-historian: record every topic into SQLite, verify the hash chain, replay, export, audit.
find_package(SQLite3 REQUIRED)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)

# The DDS-free part (schema, database, hash chain, gap tracking, batched store, verification,
# export, audit and re-execution): testable without a participant.
add_library(cstr_historian_core STATIC
  schema.cpp
  database.cpp
  hash_chain.cpp
  gap_tracker.cpp
  segments.cpp
  store.cpp
  verify.cpp
  time_window.cpp
  exporter.cpp
  mcap_writer.cpp
  mcap_export.cpp
  audit_data.cpp
  reexecution.cpp
  audit_report.cpp
  bench.cpp
)
target_include_directories(cstr_historian_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_historian_core
  PUBLIC cstr_core cstr_tooling SQLite::SQLite3 OpenSSL::Crypto nlohmann_json::nlohmann_json
  PRIVATE cstr_warnings)

# MCAP chunks are zstd-compressed when libzstd-dev is installed, uncompressed otherwise (the
# format allows both; every MCAP reader handles either).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(ZSTD QUIET IMPORTED_TARGET libzstd)
endif()
if(ZSTD_FOUND)
  target_link_libraries(cstr_historian_core PRIVATE PkgConfig::ZSTD)
  target_compile_definitions(cstr_historian_core PRIVATE CSTR_HAVE_ZSTD)
  message(STATUS "cstr-historian: MCAP chunks zstd-compressed (libzstd ${ZSTD_VERSION})")
else()
  message(STATUS "cstr-historian: libzstd-dev not found, MCAP chunks uncompressed")
endif()

add_executable(cstr-historian main.cpp topic_codec.cpp recorder.cpp replayer.cpp)
target_link_libraries(cstr-historian PRIVATE cstr_historian_core cstr_dds cstr_tooling cstr_warnings
                      SQLite::SQLite3 OpenSSL::Crypto)

# The integration tests (tests/integration/test_historian.cpp) tamper with databases through the
# sqlite3 C API and exercise the pure parts directly, so they need cstr_historian_core. That
# target list is not this directory's to edit; link it from here once the test target exists
# (deferred to the end of the top-level directory, after tests/ was added).
function(cstr_historian_link_integration_tests)
  if(TARGET cstr_integration_tests)
    target_link_libraries(cstr_integration_tests PRIVATE cstr_historian_core)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL cstr_historian_link_integration_tests)
