# The CSTR scenario across three hosts built as network namespaces, discovery through Fast DDS
# discovery servers, multicast off (scripts/multihost.sh; docs/operations.md, "Multi-host test").
# Needs root (ip netns); skipped (exit 77) where namespaces cannot be made. Runs alone: its
# timings (fail-safe, failover) must not compete with other tests for the CPU.
add_test(NAME multihost.scenario
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_multihost.sh scenario ${CMAKE_BINARY_DIR}/bin
                 ${CMAKE_CURRENT_BINARY_DIR}/scenario)
add_test(NAME multihost.cleanup_on_interrupt
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_multihost.sh interrupt ${CMAKE_BINARY_DIR}/bin
                 ${CMAKE_CURRENT_BINARY_DIR}/interrupt)
set_tests_properties(multihost.scenario multihost.cleanup_on_interrupt PROPERTIES
                     LABELS multihost RUN_SERIAL TRUE SKIP_RETURN_CODE 77)
set_tests_properties(multihost.scenario PROPERTIES TIMEOUT 300)
set_tests_properties(multihost.cleanup_on_interrupt PROPERTIES TIMEOUT 120)
