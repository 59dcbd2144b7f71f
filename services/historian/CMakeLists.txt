# cstr-historian: record every topic into SQLite, verify the hash chain, replay, export, audit.
find_package(SQLite3 REQUIRED)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)

# cstr_historian_store: the record without DDS (schema, database, hash chain, gap tracking,
# batched store, verification, export, MCAP, audit and re-execution). It links no Fast DDS, so
# the audit an auditor runs, cstr-hmi's review view and their tests need no participant.
add_library(cstr_historian_store SHARED
  store/schema.cpp
  store/database.cpp
  store/hash_chain.cpp
  store/gap_tracker.cpp
  store/segments.cpp
  store/store.cpp
  store/verify.cpp
  store/time_window.cpp
  audit/exporter.cpp
  audit/mcap_writer.cpp
  audit/mcap_export.cpp
  audit/audit_data.cpp
  audit/reexecution.cpp
  audit/alarm_table.cpp
  audit/findings.cpp
  audit/audit_sections.cpp
  audit/audit_report.cpp
  bench.cpp
)
target_include_directories(cstr_historian_store PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_historian_store
  PUBLIC cstr_core cstr_tooling SQLite::SQLite3 OpenSSL::Crypto nlohmann_json::nlohmann_json
  PRIVATE cstr_warnings)

# cstr_historian: the DDS side (topic codecs, recorder, replayer) on top of the store. Shared:
# cstr-historian, the integration tests and the fuzz targets that decode samples link it.
add_library(cstr_historian SHARED
  dds/topic_codec.cpp
  dds/recorder.cpp
  dds/replayer.cpp
)
target_include_directories(cstr_historian PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cstr_historian PUBLIC cstr_historian_store cstr_dds PRIVATE cstr_warnings)

# MCAP chunks are zstd-compressed when libzstd-dev is installed, uncompressed otherwise (the
# format allows both; every MCAP reader handles either).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(ZSTD QUIET IMPORTED_TARGET libzstd)
endif()
if(ZSTD_FOUND)
  target_link_libraries(cstr_historian_store PRIVATE PkgConfig::ZSTD)
  target_compile_definitions(cstr_historian_store PRIVATE CSTR_HAVE_ZSTD)
  message(STATUS "cstr-historian: MCAP chunks zstd-compressed (libzstd ${ZSTD_VERSION})")
else()
  message(STATUS "cstr-historian: libzstd-dev not found, MCAP chunks uncompressed")
endif()

add_executable(cstr-historian main.cpp)
target_link_libraries(cstr-historian PRIVATE cstr_historian cstr_warnings)
