# cstr_core: the control science. Pure C++ (Eigen, SUNDIALS); no DDS, no logging.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
# The project's TOML reader (CLI11's, header-only) for the field register map; private to its .cpp.
find_package(CLI11 REQUIRED)

add_library(cstr_core SHARED
  src/reactor_model.cpp
  src/linearization.cpp
  src/imc_pid_tuning.cpp
  src/pid_controller.cpp
  src/sliding_surface.cpp
  src/sliding_mode_controller.cpp
  src/cascade_sliding_mode_controller.cpp
  src/sliding_mode_analysis.cpp
  src/tuning_bounds.cpp
  src/tuning_request.cpp
  src/controller_factory.cpp
  src/cvode_integrator.cpp
  src/plant.cpp
  src/metrics.cpp
  src/closed_loop.cpp
  src/economic_study.cpp
  src/scenario.cpp
  src/command_gate.cpp
  src/plant_arbiter.cpp
  src/feed_observer.cpp
  src/product_balance_observer.cpp
  src/prediction_model.cpp
  src/qp_solver.cpp
  src/model_predictive_controller.cpp
  src/peak_guard.cpp
  src/control_session.cpp
  src/alarm_book.cpp
  src/silence_watch.cpp
  src/pairing_watch.cpp
  src/control_performance.cpp
  src/loop_supervisor.cpp
  src/request_book.cpp
  src/request_identity.cpp
  src/field_register_map.cpp
  src/ipv4_allow_list.cpp
  src/device_identification.cpp
  src/simulated_field_io.cpp
)
target_include_directories(cstr_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>)
target_link_libraries(cstr_core
  PUBLIC Eigen3::Eigen
  PRIVATE SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixdense_shared
          SUNDIALS::sunlinsoldense_shared CLI11::CLI11 cstr_warnings)
