# The SQLite store: schema, migrations, run cache, jobs, simulants, measurements, queries.
file(GLOB_RECURSE DB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(DB_SOURCES)
  add_library(regocal_db STATIC ${DB_SOURCES})
  target_precompile_headers(regocal_db PRIVATE ${REGOCAL_PCH_HEADERS})
  set(_scope PUBLIC)
else()
  add_library(regocal_db INTERFACE)
  set(_scope INTERFACE)
endif()
# Sees its own room and the engine API only (cmake/layering.cmake).
regocal_room_view(db DB_INCLUDE_DIR)
target_include_directories(regocal_db ${_scope} ${DB_INCLUDE_DIR})
target_link_libraries(regocal_db ${_scope} regocal_engine_api SQLite::SQLite3 OpenSSL::Crypto Threads::Threads)
