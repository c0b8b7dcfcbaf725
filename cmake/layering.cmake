# The layering of the rooms (docs/architecture.md), enforced by the compiler: db/ and optimizer/
# are compiled with include directories that hold only their own room and the engine API, so
# `#include "engine/system/system.hpp"` (or "db/..." from optimizer/) there fails to compile with
# "No such file or directory". The views are trees of symbolic links in the build directory,
# re-created at every configure so a header dropped from a list does not linger.
# tests/check_layering.sh checks the same rules by reading the includes, for every room.

set(REGOCAL_INCLUDE_VIEWS ${PROJECT_BINARY_DIR}/include_views)

# Creates a view named `view` in which each of `headers` (paths relative to the project root) is a
# link to the source file, and returns its directory in `out_dir`.
function(regocal_header_view view out_dir)
  set(root ${REGOCAL_INCLUDE_VIEWS}/${view})
  file(REMOVE_RECURSE ${root})
  foreach(h ${ARGN})
    if(NOT EXISTS ${PROJECT_SOURCE_DIR}/${h})
      message(FATAL_ERROR "include view ${view}: ${h} does not exist")
    endif()
    get_filename_component(dir ${root}/${h} DIRECTORY)
    file(MAKE_DIRECTORY ${dir})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${h} ${root}/${h} SYMBOLIC)
  endforeach()
  set(${out_dir} ${root} PARENT_SCOPE)
endfunction()

# A view holding one whole room (a link to its folder): its own headers and nothing else.
function(regocal_room_view room out_dir)
  set(root ${REGOCAL_INCLUDE_VIEWS}/room_${room})
  file(REMOVE_RECURSE ${root})
  file(MAKE_DIRECTORY ${root})
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${room} ${root}/${room} SYMBOLIC)
  set(${out_dir} ${root} PARENT_SCOPE)
endfunction()
