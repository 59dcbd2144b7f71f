# Smoke tests: every executable answers --help and --version, and refuses bad arguments.
set(CSTR_EXECUTABLES cstr-sim cstr-vplc cstr-field-bench)
if(CSTR_BUILD_DDS)
  list(APPEND CSTR_EXECUTABLES cstr-plant cstr-controller cstr-supervisor cstrctl cstr-historian cstr-wakeup-probe
       cstr-hmi cstr-bench-control-timing)
endif()
foreach(exe IN LISTS CSTR_EXECUTABLES)
  add_test(NAME cli.${exe}.help COMMAND ${exe} --help)
  add_test(NAME cli.${exe}.version COMMAND ${exe} --version)
  set_tests_properties(cli.${exe}.version PROPERTIES PASS_REGULAR_EXPRESSION "${exe} ${PROJECT_VERSION}")
  add_test(NAME cli.${exe}.bad_option COMMAND ${exe} --no-such-option)
  set_tests_properties(cli.${exe}.help cli.${exe}.version cli.${exe}.bad_option PROPERTIES LABELS cli)
  set_tests_properties(cli.${exe}.bad_option PROPERTIES WILL_FAIL TRUE)
endforeach()

# cstr-sim: the JSON contract of the paper study, and refusals with the value and the range.
add_test(NAME cli.cstr-sim.paper_json COMMAND cstr-sim paper --json --no-plot --out-dir ${CMAKE_BINARY_DIR}/test-out)
set_tests_properties(cli.cstr-sim.paper_json PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "\"controller\": \"pid\".*\"rise_time\": 2\\.91.*\"scenario\": \"paper\"")
# The hybrid has no overshoot, so no peak: Table 1 says n/a, not the end of the window (20.000).
add_test(NAME cli.cstr-sim.paper_peak_time_na COMMAND cstr-sim paper --no-plot --out-dir ${CMAKE_BINARY_DIR}/test-out)
set_tests_properties(cli.cstr-sim.paper_peak_time_na PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "HYBRID[^\n]*0\\.997 \\| n/a" FAIL_REGULAR_EXPRESSION "\\| 20\\.000")
add_test(NAME cli.cstr-sim.unknown_scenario COMMAND cstr-sim no-such-scenario --no-plot)
set_tests_properties(cli.cstr-sim.unknown_scenario PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "scenario = 'no-such-scenario' is unknown; allowed: paper")
add_test(NAME cli.cstr-sim.unknown_scenario_exit COMMAND cstr-sim no-such-scenario --no-plot)
set_tests_properties(cli.cstr-sim.unknown_scenario_exit PROPERTIES LABELS cli WILL_FAIL TRUE)
add_test(NAME cli.cstr-sim.negative_lambda COMMAND cstr-sim paper --lambda -0.5 --no-plot)
set_tests_properties(cli.cstr-sim.negative_lambda PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "lambda = -0.5 is out of range; allowed: > 0")
add_test(NAME cli.cstr-sim.unreachable COMMAND cstr-sim step-up --setpoint 1.4 --no-plot)
set_tests_properties(cli.cstr-sim.unreachable PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "setpoint C_B = 1.4 mol/L is unreachable.*allowed: \\[0, 1.266\\]")
add_test(NAME cli.cstr-sim.delay_out_of_range COMMAND cstr-sim step-up --delay-samples 5000 --no-plot)
set_tests_properties(cli.cstr-sim.delay_out_of_range PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "--delay-samples: Value 5000 not in range 0 to 1000")
add_test(NAME cli.cstr-sim.unknown_controller COMMAND cstr-sim paper -c fuzzy --no-plot)
set_tests_properties(cli.cstr-sim.unknown_controller PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "algorithm = 'fuzzy' is unknown; allowed: pid, imc-pid, smc, hybrid")
# cascade-smc (docs/sliding-mode-design.md): listed, in the default set of the nonlinear studies,
# refused on the linear paper study (no absolute C_A), and the benchmark's JSON contract.
add_test(NAME cli.cstr-sim.help_lists_cascade COMMAND cstr-sim --help)
set_tests_properties(cli.cstr-sim.help_lists_cascade PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "cascade-smc")
add_test(NAME cli.cstr-sim.disturbance_default_has_cascade
         COMMAND cstr-sim disturbance --json --no-plot --out-dir ${CMAKE_BINARY_DIR}/test-out)
set_tests_properties(cli.cstr-sim.disturbance_default_has_cascade PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "\"controller\": \"imc-pid\".*\"controller\": \"cascade-smc\"")
add_test(NAME cli.cstr-sim.cascade_refuses_linear_plant COMMAND cstr-sim paper -c cascade-smc --no-plot
         --out-dir ${CMAKE_BINARY_DIR}/test-out)
set_tests_properties(cli.cstr-sim.cascade_refuses_linear_plant PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "cascade-smc needs absolute C_A and C_B")
add_test(NAME cli.cstr-sim.mpc_refuses_linear_plant COMMAND cstr-sim paper -c mpc --no-plot
         --out-dir ${CMAKE_BINARY_DIR}/test-out)
set_tests_properties(cli.cstr-sim.mpc_refuses_linear_plant PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "mpc needs absolute C_A and C_B")
add_test(NAME cli.cstr-sim.benchmark_json COMMAND cstr-sim benchmark -c imc-pid,cascade-smc --json --no-plot
         --out-dir ${CMAKE_BINARY_DIR}/test-out/benchmark)
set_tests_properties(cli.cstr-sim.benchmark_json PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "\"case\": \"feed-up\".*\"iae_ratio_imc_pid\".*\"worst_plant\".*\"case\": \"delay-feed-up\"")
add_test(NAME cli.cstr-plant.unreachable_setpoint COMMAND cstr-plant --setpoint 1.5)
set_tests_properties(cli.cstr-plant.unreachable_setpoint PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "setpoint = 1.5 is out of range; allowed: \\[0.000000, 1.265")
add_test(NAME cli.cstr-controller.bad_parameter COMMAND cstr-controller --id x --algorithm hybrid --set k=-1)
set_tests_properties(cli.cstr-controller.bad_parameter PROPERTIES LABELS cli
  PASS_REGULAR_EXPRESSION "k = -1 is out of range; allowed: >= 0")
# A device address outside the register map's [device] allow stops cstr-plant at start with exit
# code 2, naming the host and the list (docs/field_io.md): the shipped map with another host.
if(CSTR_BUILD_DDS)
  add_test(NAME cli.cstr-plant.io_host_not_allowed
           COMMAND sh -c "f=$(mktemp) && sed 's/^host = .*/host = \"10.9.9.9\"/' \"$1\" > \"$f\" && \"$2\" --io modbus --io-config \"$f\"; rc=$?; rm -f \"$f\"; echo \"exit $rc\""
                   sh ${CMAKE_SOURCE_DIR}/deploy/config/field-io-vplc.toml $<TARGET_FILE:cstr-plant>)
  set_tests_properties(cli.cstr-plant.io_host_not_allowed PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION
    "\\[device\\] host = \"10\\.9\\.9\\.9\" is not in \\[device\\] allow = \\[\"127\\.0\\.0\\.0/8\"\\]; allowed: an address in one of them.*exit 2")
endif()

# Deployment files (docs/operations.md): the example configs run and are validated by the
# executables; the systemd units, discovery XML, Dockerfile and compose file are checked statically.
if(CSTR_BUILD_DDS)
  add_test(NAME deploy.check_configs COMMAND ${CMAKE_SOURCE_DIR}/scripts/check_configs.sh ${CMAKE_BINARY_DIR}/bin)
  add_test(NAME deploy.check_deploy COMMAND ${CMAKE_SOURCE_DIR}/scripts/check_deploy.sh --bin ${CMAKE_BINARY_DIR}/bin)
  # check_configs runs every service; check_deploy starts nothing (static checks), so one slot.
  set_tests_properties(deploy.check_configs PROPERTIES LABELS "cli;deploy" ${CSTR_LOOP_TEST} TIMEOUT 180)
  set_tests_properties(deploy.check_deploy PROPERTIES LABELS "cli;deploy" TIMEOUT 180)
endif()

# The main job (scripts/demo.sh runs it after building): the whole scenario in a short mode, over
# DDS with every service; it must exit 0, with a verified record, an audit report and its plot.
if(CSTR_BUILD_DDS)
  add_test(NAME demo.short
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/demo.py --build ${CMAKE_BINARY_DIR} --hold 1
                   --out ${CMAKE_BINARY_DIR}/test-out/demo)
  set_tests_properties(demo.short PROPERTIES LABELS "demo;integration" ${CSTR_LOOP_TEST} TIMEOUT 300
                       PASS_REGULAR_EXPRESSION "record verified.*audit report: .*audit.md.*trend plot: .*\\.png")
  # The same with DDS Security on everywhere (docs/reliability.md, "Security").
  add_test(NAME demo.secure
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/demo.py --build ${CMAKE_BINARY_DIR} --hold 1 --secure
                   --out ${CMAKE_BINARY_DIR}/test-out/demo-secure)
  set_tests_properties(demo.secure PROPERTIES LABELS "demo;integration" ${CSTR_LOOP_TEST} TIMEOUT 300
                       PASS_REGULAR_EXPRESSION "DDS Security on.*record verified.*audit report: .*audit.md")
  # The same scenario through the virtual PLC over Modbus TCP on loopback (docs/field_io.md): the
  # plant declares the device, both feed steps reach the vPLC's process, the vPLC exits 0 after
  # following the plant's heartbeat, and the audit names the device as the plant's source.
  add_test(NAME demo.modbus
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/demo.py --build ${CMAKE_BINARY_DIR} --hold 1 --io modbus
                   --out ${CMAKE_BINARY_DIR}/test-out/demo-modbus)
  set_tests_properties(demo.modbus PROPERTIES LABELS "demo;integration" ${CSTR_LOOP_TEST} TIMEOUT 180
                       PASS_REGULAR_EXPRESSION "measurements come from modbus 127\\.0\\.0\\.1:[0-9]+ unit 1.*cstr-vplc \\(pid [0-9]+\\) stopped and reaped: [0-9]+ scans.*record verified.*plant source: field I/O over Modbus TCP.*audit report: .*audit.md")
  # Weeks of uptime, measured in an hour (scripts/endurance.py, issue 25): its 5-minute form, the
  # schedule compressed (a swap every 10 s, a kill -9 every 25 s, a step every 15 s); it fails on a
  # service dying, a swap or failover not done, the HMI's stream ending, samples lost, or growth.
  # Its output directory is emptied first (a fixture), so that only this run's results are there.
  # It takes one slot and starts first (COST), beside the other tests one at a time: it passed so
  # beside 16 integration tests (docs/reliability.md, "How the tests share the host").
  add_test(NAME endurance.short.clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_BINARY_DIR}/test-out/endurance)
  add_test(NAME endurance.short
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/endurance.py --build ${CMAKE_BINARY_DIR} --minutes 5
                   --out ${CMAKE_BINARY_DIR}/test-out/endurance)
  set_tests_properties(endurance.short.clean PROPERTIES LABELS "endurance;integration" FIXTURES_SETUP endurance_out)
  set_tests_properties(endurance.short PROPERTIES LABELS "endurance;integration" COST 10000 TIMEOUT 600
                       FIXTURES_REQUIRED endurance_out)
endif()

# The shared command-line grammar: options in any position, config-file errors, --json's one
# document and its exit code, tune's keys (tests/cli/cli_contract.py).
if(CSTR_BUILD_DDS)
  add_test(NAME cli.contract COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/cli/cli_contract.py ${CMAKE_BINARY_DIR}/bin)
  set_tests_properties(cli.contract PROPERTIES LABELS cli ${CSTR_LOOP_TEST} TIMEOUT 180)
endif()

# cstrctl watch in a pseudo-terminal against real services: it draws, refreshes, quits on Ctrl-C.
if(CSTR_BUILD_DDS)
  add_test(NAME cli.watch_pty COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/cli/watch_pty.py ${CMAKE_BINARY_DIR}/bin)
  set_tests_properties(cli.watch_pty PROPERTIES LABELS "cli;integration" ${CSTR_LOOP_TEST} TIMEOUT 120)
endif()

# Doc test: every shell block of README.md runs as written (tests/cli/readme_commands.py).
if(CSTR_BUILD_DDS)
  add_test(NAME doc.readme_commands
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/cli/readme_commands.py ${CMAKE_SOURCE_DIR}/README.md
                   ${CMAKE_BINARY_DIR}/test-out/readme)
  set_tests_properties(doc.readme_commands PROPERTIES LABELS "doc;integration" ${CSTR_LOOP_TEST} TIMEOUT 900)
endif()

# Scheduling options (docs/operations.md, "Real-time scheduling"): bad values are refused naming
# the option, and a missing privilege is one warning that names it (run as nobody; needs root).
if(CSTR_BUILD_DDS)
  add_test(NAME cli.cstr-plant.bad_cpus COMMAND cstr-plant --cpus 99)
  set_tests_properties(cli.cstr-plant.bad_cpus PROPERTIES LABELS cli
    PASS_REGULAR_EXPRESSION "--cpus = '99' is invalid \\('99' is out of range\\); allowed: a list such as 0,2-3 of CPUs in \\[0, ")
  add_test(NAME cli.cstr-controller.bad_rt_priority COMMAND cstr-controller --id x --rt-priority 100)
  set_tests_properties(cli.cstr-controller.bad_rt_priority PROPERTIES LABELS cli
    PASS_REGULAR_EXPRESSION "--rt-priority: Value 100 not in range 0 to 99")
  add_test(NAME cli.scheduling.privilege_warning
           COMMAND sh -c "[ \"$(id -u)\" = 0 ] || exit 77; exec runuser -u nobody -- \"$0\" --rt-priority 40 --seconds 0.1"
                   $<TARGET_FILE:cstr-wakeup-probe>)
  set_tests_properties(cli.scheduling.privilege_warning PROPERTIES LABELS cli SKIP_RETURN_CODE 77
    PASS_REGULAR_EXPRESSION "real-time priority 40 \\(SCHED_FIFO\\) refused: Operation not permitted; it needs CAP_SYS_NICE or RLIMIT_RTPRIO >= 40")
endif()

# --metrics (docs/operations.md, "Metrics"): a bad address is refused naming the value and the
# allowed forms, before anything binds.
if(CSTR_BUILD_DDS)
  add_test(NAME cli.cstr-plant.bad_metrics_port COMMAND cstr-plant --metrics 70000)
  set_tests_properties(cli.cstr-plant.bad_metrics_port PROPERTIES LABELS cli
    PASS_REGULAR_EXPRESSION "metrics = '70000' is invalid \\(port 70000 is out of range\\); allowed: PORT, :PORT or IPV4:PORT, PORT in 1..65535")
  add_test(NAME cli.cstr-controller.bad_metrics_host COMMAND cstr-controller --id x --algorithm pid --metrics nohost:9464)
  set_tests_properties(cli.cstr-controller.bad_metrics_host PROPERTIES LABELS cli
    PASS_REGULAR_EXPRESSION "metrics = 'nohost:9464' is invalid \\('nohost' is not an IPv4 address\\)")
  add_test(NAME cli.cstr-supervisor.bad_metrics_exit COMMAND cstr-supervisor --metrics x)
  set_tests_properties(cli.cstr-supervisor.bad_metrics_exit PROPERTIES LABELS cli WILL_FAIL TRUE)
  add_test(NAME cli.cstr-historian.bad_metrics COMMAND cstr-historian record --db /nonexistent/x.db --metrics "[::1]:9464")
  set_tests_properties(cli.cstr-historian.bad_metrics PROPERTIES LABELS cli
    PASS_REGULAR_EXPRESSION "metrics = '\\[::1\\]:9464' is invalid \\(IPv6 addresses are not supported by civetweb here\\)")
endif()

# scripts/make_certs.sh: the hmi and viewer roles' grants, the TLS server certificate with its SANs.
add_test(NAME cli.make_certs COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/make_certs_test.sh)
set_tests_properties(cli.make_certs PROPERTIES LABELS cli TIMEOUT 60)
