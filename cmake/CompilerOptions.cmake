# Warning and sanitizer flags applied to every Fringe target through fringe_options.
add_library(fringe_options INTERFACE)
target_compile_options(fringe_options INTERFACE -Wall -Wextra -Wpedantic)
if(FRINGE_WERROR)
  target_compile_options(fringe_options INTERFACE -Werror)
endif()
if(FRINGE_SANITIZE)
  target_compile_options(fringe_options INTERFACE -fsanitize=address,undefined
                                                  -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(fringe_options INTERFACE -fsanitize=address,undefined)
endif()

# fringe_library(NAME folder SOURCES ... LINKS ...): one library target per folder, aliased
# fringe::NAME, with the repository root on its include path (#include "imaging/image_io.h").
function(fringe_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINKS" ${ARGN})
  add_library(fringe_${name} ${ARG_SOURCES})
  add_library(fringe::${name} ALIAS fringe_${name})
  target_include_directories(fringe_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(fringe_${name} PUBLIC ${ARG_LINKS} PRIVATE fringe_options)
endfunction()
