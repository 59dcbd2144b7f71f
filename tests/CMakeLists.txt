find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(unit)
add_subdirectory(cli)
# Fuzz targets (CSTR_FUZZ, clang) and, always, the replay of their regression corpora.
add_subdirectory(fuzz)
if(CSTR_BUILD_DDS)
  add_subdirectory(integration)
  add_subdirectory(multihost)
  add_subdirectory(hmi)
endif()
