# The Modbus field backend against the real virtual PLC (cstr-vplc) on loopback: each test starts
# its own cstr-vplc on a free port, owned by the integration harness's Process (killed by pid and
# reaped even when the test fails). No DDS, so not in cstr_integration_tests.
add_executable(cstr_field_io_tests test_modbus_field_io.cpp)
target_link_libraries(cstr_field_io_tests PRIVATE cstr_test_harness cstr_field_io GTest::gtest_main cstr_warnings)
target_compile_definitions(cstr_field_io_tests PRIVATE CSTR_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
                           CSTR_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(cstr_field_io_tests cstr-vplc)
# RUN_SERIAL: the tests measure reconnection and fail-safe times in periods of 10 ms.
gtest_discover_tests(cstr_field_io_tests PROPERTIES LABELS integration TIMEOUT 120 RUN_SERIAL TRUE)
