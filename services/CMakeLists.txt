find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(prometheus-cpp REQUIRED)  # prometheus-cpp-dev (Debian ships no version file): the --metrics endpoint
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)  # libsystemd-dev: sd_notify
# libmodbus-dev (Debian 12: 3.1.6): Modbus TCP field I/O (services/field_io) and cstr-vplc.
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus>=3.1.6)

# Helpers shared by every executable: CLI conventions, logging set-up, plotting, JSON.
add_library(cstr_tooling SHARED
  common/cli.cpp
  common/plot.cpp
  common/scheduling.cpp
  common/service.cpp
  common/stuck_guard.cpp
  common/telemetry.cpp
)
target_include_directories(cstr_tooling PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common/include)
target_link_libraries(cstr_tooling PUBLIC cstr_core spdlog::spdlog CLI11::CLI11 nlohmann_json::nlohmann_json
                      prometheus-cpp::pull PRIVATE PkgConfig::SYSTEMD cstr_warnings)
# endpoint_totals.hpp only (plain atomics): the metrics read a participant's totals without Fast DDS.
target_include_directories(cstr_tooling PRIVATE ${CMAKE_SOURCE_DIR}/common/dds/include)

add_subdirectory(sim)
add_subdirectory(field_io)
add_subdirectory(vplc)
if(CSTR_BUILD_DDS)
  add_subdirectory(plant)
  add_subdirectory(controller)
  add_subdirectory(supervisor)
  add_subdirectory(cstrctl)
  add_subdirectory(historian)
  add_subdirectory(hmi)
  add_subdirectory(bench)
endif()

# `cmake --install build --prefix P`: P/bin, P/lib (RUNPATH $ORIGIN/../lib), P/share/cstr/{qos,web}.
install(TARGETS cstr_core cstr_tooling LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS cstr_field_io LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS cstr-sim cstr-vplc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(CSTR_BUILD_DDS)
  install(TARGETS cstr_msgs cstr_dds cstr_supervisor cstr_historian_store cstr_historian LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(TARGETS cstr-plant cstr-controller cstr-supervisor cstrctl cstr-historian cstr-hmi
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
