find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(unit)
add_subdirectory(cli)
if(CSTR_BUILD_DDS)
  add_subdirectory(integration)
endif()
