# CSTR_SANITIZE=address,undefined or thread; applied to everything we build.
set(CSTR_SANITIZE "" CACHE STRING "Sanitizers to enable (address,undefined | thread)")
if(CSTR_SANITIZE)
  add_compile_options(-fsanitize=${CSTR_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${CSTR_SANITIZE})
endif()
