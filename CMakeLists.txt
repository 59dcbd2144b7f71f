cmake_minimum_required(VERSION 3.22)
project(cstr_control VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Every executable lands in <build>/bin, every library in <build>/lib.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_BUILD_RPATH ${CMAKE_BINARY_DIR}/lib)
# Data files (QoS profiles, the HMI's page) beside bin/ as share/cstr, in the build tree as
# installed: the executables find them from their own path (common/dds/include/cstr/dds/data_dir.hpp).
include(GNUInstallDirs)
set(CSTR_SHARE_DIR ${CMAKE_BINARY_DIR}/share/cstr)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(Warnings)
include(Sanitizers)

option(CSTR_BUILD_DDS "Build the DDS services (needs Fast DDS)" ON)
option(CSTR_BUILD_TESTS "Build the tests" ON)

configure_file(cmake/version.hpp.in ${CMAKE_BINARY_DIR}/generated/cstr/version.hpp @ONLY)

add_subdirectory(common)
if(CSTR_BUILD_DDS)
  add_subdirectory(idl)
endif()
add_subdirectory(services)
if(CSTR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
