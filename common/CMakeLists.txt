add_subdirectory(core)
if(CSTR_BUILD_DDS)
  add_subdirectory(dds)
endif()
