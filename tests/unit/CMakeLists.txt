# One binary for every unit test of the core: microseconds per test, no DDS.
add_executable(cstr_unit_tests
  test_reactor_model.cpp
  test_linearization.cpp
  test_imc_tuning.cpp
  test_pid_controller.cpp
  test_sliding_mode.cpp
  test_setpoint_weight.cpp
  test_tuning_bounds.cpp
  test_parameter_keys.cpp
  test_cascade_smc.cpp
  test_cvode_integrator.cpp
  test_metrics.cpp
  test_scenarios.cpp
  test_plant_arbiter.cpp
  test_control_session.cpp
  test_loop_enums.cpp
  test_peak_guard.cpp
  test_alarm_book.cpp
  test_control_performance.cpp
  test_event_throttle.cpp
  test_silence_watch.cpp
  test_pairing_watch.cpp
  test_loop_supervisor.cpp
  test_identifiers.cpp
  test_request_book.cpp
  test_tuning_request.cpp
  test_request_identity.cpp
  test_field_register_map.cpp
  test_feed_in_force.cpp
  test_device_identification.cpp
  test_simulated_field_io.cpp
  test_qp_solver.cpp
  test_mpc.cpp
)
target_link_libraries(cstr_unit_tests PRIVATE cstr_core GTest::gtest_main cstr_warnings)
# NLopt (libnlopt-cxx-dev) is the independent oracle of the MPC's QP solver (test_qp_solver.cpp):
# linked by this test binary only, never by cstr_core or a product executable.
# Found by pkg-config: its CMake package shares the name NLopt with the C library's (libnlopt-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(NLOPT_CXX REQUIRED IMPORTED_TARGET nlopt_cxx>=2.7)
target_link_libraries(cstr_unit_tests PRIVATE PkgConfig::NLOPT_CXX)
# test_tuning_bounds reads the shipped deploy/config/controller-*.toml, test_field_register_map field-io-vplc.toml.
target_compile_definitions(cstr_unit_tests PRIVATE CSTR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(cstr_unit_tests PROPERTIES LABELS unit)

# The services' pure parts, no process: services/common's telemetry (--metrics address, state
# gauges), CLI words and StuckGuard, and the historian's store, audit, MCAP writer and status codec.
# They link the services' libraries, so not in the core's binary.
add_executable(cstr_services_unit_tests test_telemetry.cpp test_cli_words.cpp test_stuck_guard.cpp)
target_link_libraries(cstr_services_unit_tests PRIVATE cstr_tooling cstr_test_harness GTest::gtest_main cstr_warnings)
if(CSTR_BUILD_DDS)  # the historian's status codec decodes the IDL types
  target_sources(cstr_services_unit_tests PRIVATE test_historian_store.cpp test_audit_findings.cpp test_mcap.cpp)
  target_link_libraries(cstr_services_unit_tests PRIVATE cstr_historian)
endif()
gtest_discover_tests(cstr_services_unit_tests PROPERTIES LABELS unit)
