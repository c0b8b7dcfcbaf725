# The DEM engine: knows particles, contacts, walls, time stepping and experiments; nothing of
# SQLite, HTTP or optimisation. One concept per file pair; sources are picked up by folder.
file(GLOB_RECURSE ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(regocal_engine STATIC ${ENGINE_SOURCES})
target_include_directories(regocal_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(regocal_engine PUBLIC REGOCAL_ENGINE_VERSION="${REGOCAL_ENGINE_VERSION}")
target_link_libraries(regocal_engine PUBLIC nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
