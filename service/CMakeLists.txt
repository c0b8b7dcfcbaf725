# HTTP API and the `regocal` command line: thin over engine/, db/ and optimizer/.
file(GLOB_RECURSE SERVICE_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/http/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
if(SERVICE_LIB_SOURCES)
  add_library(regocal_service STATIC ${SERVICE_LIB_SOURCES})
  target_precompile_headers(regocal_service PRIVATE ${REGOCAL_PCH_HEADERS})
  set(_scope PUBLIC)
else()
  add_library(regocal_service INTERFACE)
  set(_scope INTERFACE)
endif()
target_link_libraries(regocal_service ${_scope} regocal_engine regocal_db regocal_optimizer PkgConfig::HTTPLIB)
# The MPI evaluation farm: only service/common/mpi_*.cpp include <mpi.h>; the definition is
# private so no other object changes with it. MPI is optional: without it the same files compile
# to a session that never starts a farm (mpi_farm() is null) and refuses a multi-rank launch.
if(MPI_CXX_FOUND)
  target_compile_definitions(regocal_service PRIVATE REGOCAL_WITH_MPI)
  target_link_libraries(regocal_service PRIVATE MPI::MPI_CXX)
endif()

# Each subcommand is one file in cli/ that registers itself; they are compiled straight into the
# executable so no registration is dropped by the linker.
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(regocal ${CLI_SOURCES})
target_link_libraries(regocal PRIVATE regocal_service)
target_precompile_headers(regocal PRIVATE ${REGOCAL_PCH_HEADERS})

# Files the server ships inside the binary, so that what it serves cannot be redirected to a path
# on disk: the experiment library (configs/experiments/*.json, the names of {"config_ref": NAME}),
# the simulant-sheet recipe (configs/simulant_jobs.json)
# and the web page (service/web/*). CMake re-runs when one changes; configure_file rewrites the
# generated source only when its text changed.
function(regocal_embed out_var template)
  set(_entries "")
  foreach(f ${ARGN})
    get_filename_component(_name ${f} NAME)
    file(READ ${f} _text)
    string(APPEND _entries "    {\"${_name}\", R\"regocal_embed(${_text})regocal_embed\"},\n")
  endforeach()
  set(EMBEDDED_FILES "${_entries}")
  get_filename_component(_out ${template} NAME_WE)
  configure_file(${template} ${CMAKE_CURRENT_BINARY_DIR}/${_out}.cpp @ONLY)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${ARGN})
  set(${out_var} ${CMAKE_CURRENT_BINARY_DIR}/${_out}.cpp PARENT_SCOPE)
endfunction()
file(GLOB SHIPPED_EXPERIMENTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/configs/experiments/*.json)
regocal_embed(SHIPPED_EXPERIMENTS_CPP ${CMAKE_CURRENT_SOURCE_DIR}/http/shipped_experiments.cpp.in ${SHIPPED_EXPERIMENTS})
target_sources(regocal_service PRIVATE ${SHIPPED_EXPERIMENTS_CPP})
file(GLOB WEB_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/*.html ${CMAKE_CURRENT_SOURCE_DIR}/web/*.js ${CMAKE_CURRENT_SOURCE_DIR}/web/*.css)
regocal_embed(WEB_FILES_CPP ${CMAKE_CURRENT_SOURCE_DIR}/http/web_files.cpp.in ${WEB_FILES})
target_sources(regocal_service PRIVATE ${WEB_FILES_CPP})
# How a simulant sheet becomes a job (service/common/simulant_job.cpp).
regocal_embed(SIMULANT_RECIPE_CPP ${CMAKE_CURRENT_SOURCE_DIR}/common/simulant_recipe.cpp.in ${PROJECT_SOURCE_DIR}/configs/simulant_jobs.json)
target_sources(regocal_service PRIVATE ${SIMULANT_RECIPE_CPP})
