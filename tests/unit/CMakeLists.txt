# One binary for every unit test of the core: microseconds per test, no DDS.
add_executable(cstr_unit_tests
  test_reactor_model.cpp
)
target_link_libraries(cstr_unit_tests PRIVATE cstr_core GTest::gtest_main cstr_warnings)
gtest_discover_tests(cstr_unit_tests PROPERTIES LABELS unit)
