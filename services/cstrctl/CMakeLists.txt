add_executable(cstrctl main.cpp client.cpp output.cpp watch.cpp watch_view.cpp)
target_link_libraries(cstrctl PRIVATE cstr_dds cstr_tooling cstr_warnings)
