find_package(GTest REQUIRED)
include(GoogleTest)

# How the tests share the host (ctest -j3, CMakePresets.json; docs/reliability.md, "How the tests
# share the host"). A test that runs a control loop takes 2 of the 3 slots (CSTR_LOOP_TEST), so
# no two loops run at once, as on the 2 cores no two such tests should; beside it runs one light
# test (a unit test, a CLI check) or the endurance run, whose 5 minutes would otherwise stand
# alone. Tests that load the host or time the field I/O in 10 ms periods have it to themselves
# (RUN_SERIAL).
set(CSTR_LOOP_TEST PROCESSORS 2)

# The test harness (tests/integration/harness.hpp: processes owned and reaped by pid, a directory
# per test, waiting on conditions) and the tests' SQLite reader (sql_file.hpp), compiled once for
# every test binary that uses them.
add_library(cstr_test_harness STATIC integration/harness.cpp)
target_include_directories(cstr_test_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/integration)
target_link_libraries(cstr_test_harness PUBLIC GTest::gtest PRIVATE cstr_warnings)
target_compile_definitions(cstr_test_harness PRIVATE CSTR_BIN_DIR="${CMAKE_BINARY_DIR}/bin")

add_subdirectory(unit)
add_subdirectory(cli)
add_subdirectory(field_io)
# Fuzz targets (CSTR_FUZZ, clang) and, always, the replay of their regression corpora.
add_subdirectory(fuzz)
if(CSTR_BUILD_DDS)
  add_subdirectory(integration)
  add_subdirectory(multihost)
  add_subdirectory(hmi)
endif()

# Every C++ source against .clang-format (scripts/check_style.sh --all, seconds). clang-tidy
# (--tidy) is not here: about a minute per file on 2 cores; developers run it on what they change.
add_test(NAME style.format COMMAND ${CMAKE_SOURCE_DIR}/scripts/check_style.sh --all)
set_tests_properties(style.format PROPERTIES LABELS style TIMEOUT 120)
# No function of common/ or services/ longer than 120 lines (docs/architecture.md, "Short functions").
add_test(NAME style.function_length COMMAND python3 ${CMAKE_SOURCE_DIR}/scripts/lib/function_length.py
                                            ${CMAKE_SOURCE_DIR})
set_tests_properties(style.function_length PROPERTIES LABELS style TIMEOUT 60)
