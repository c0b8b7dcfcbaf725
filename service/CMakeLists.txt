# HTTP API and the `regocal` command line: thin over engine/, db/ and optimizer/.
file(GLOB_RECURSE SERVICE_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/http/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
if(SERVICE_LIB_SOURCES)
  add_library(regocal_service STATIC ${SERVICE_LIB_SOURCES})
  set(_scope PUBLIC)
else()
  add_library(regocal_service INTERFACE)
  set(_scope INTERFACE)
endif()
target_link_libraries(regocal_service ${_scope} regocal_engine regocal_db regocal_optimizer PkgConfig::HTTPLIB)

# Each subcommand is one file in cli/ that registers itself; they are compiled straight into the
# executable so no registration is dropped by the linker.
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(regocal ${CLI_SOURCES})
target_link_libraries(regocal PRIVATE regocal_service)
