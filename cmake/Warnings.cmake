# Warnings as an INTERFACE target, so generated code (fastddsgen) is not held to them.
add_library(cstr_warnings INTERFACE)
target_compile_options(cstr_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Wnon-virtual-dtor
  -Wold-style-cast -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion)
