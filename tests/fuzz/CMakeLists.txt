# libFuzzer targets for every parser of untrusted input (scripts/fuzz.sh builds and runs them),
# and, in every build, the replay of their corpora: each target's entry point is also linked with
# replay_main.cpp, and ctest feeds it every file of tests/fuzz/corpus/<target>/. A crash found
# by fuzzing is kept there, so it stays a test after it is fixed.
option(CSTR_FUZZ "Build the libFuzzer targets (clang only; with CSTR_SANITIZE=address,undefined,fuzzer-no-link)" OFF)
if(CSTR_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "CSTR_FUZZ needs clang (libFuzzer); this is ${CMAKE_CXX_COMPILER_ID}")
endif()

function(cstr_fuzz_target name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(fuzz_replay_${name} ${name}.cpp replay_main.cpp ${F_SOURCES})
  target_link_libraries(fuzz_replay_${name} PRIVATE ${F_LIBS} cstr_warnings)
  add_test(NAME fuzz.${name}.corpus COMMAND fuzz_replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz.${name}.corpus PROPERTIES LABELS fuzz TIMEOUT 300)
  if(CSTR_FUZZ)
    add_executable(fuzz_${name} ${name}.cpp ${F_SOURCES})
    target_link_libraries(fuzz_${name} PRIVATE ${F_LIBS} cstr_warnings)
    target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endif()
endfunction()

# ControllerConfig::set (cstr-controller --set, live tuning values).
cstr_fuzz_target(controller_config LIBS cstr_core)

if(CSTR_BUILD_DDS)
  # Fast DDS XML profiles through loadQosProfiles (--qos, FASTRTPS_DEFAULT_PROFILES_FILE).
  cstr_fuzz_target(qos_xml LIBS cstr_dds)
  # The supervisor's request validation (typed cstr/request, from its text form or raw CDR).
  cstr_fuzz_target(supervisor_request LIBS cstr_supervisor)
  # The historian: rows of a (possibly tampered) database decoded into samples, whole database
  # files as replay/export/verify read them, and the --from/--to time windows.
  cstr_fuzz_target(historian_row LIBS cstr_historian)
  cstr_fuzz_target(historian_file LIBS cstr_historian)
  cstr_fuzz_target(historian_time_window LIBS cstr_historian_store)
endif()
