# The DEM engine: knows particles, contacts, walls, time stepping and experiments; nothing of
# SQLite, HTTP or optimisation. One concept per file pair; sources are picked up by folder.
file(GLOB_RECURSE ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(regocal_engine STATIC ${ENGINE_SOURCES})
target_precompile_headers(regocal_engine PRIVATE ${REGOCAL_PCH_HEADERS})
target_include_directories(regocal_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(regocal_engine PUBLIC REGOCAL_ENGINE_VERSION="${REGOCAL_ENGINE_VERSION}")
target_link_libraries(regocal_engine PUBLIC nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
# The engine's instruction set. REGOCAL_ENGINE_ARCH=auto (the default) compiles the engine for
# x86-64-v3 (AVX2, FMA, BMI2) when the build machine has it, else for the project's x86-64-v2; any
# other value is passed to -march. Multiply-adds are never fused (-ffp-contract=off), so every
# choice gives the same bits: measured identical particles.csv and result.json on repose quick and
# the pin slice, v2 against v3 builds; v3 ran both 4 % faster (pinned side by side, docs/
# benchmarks.md, "The engine's instruction set"). Fused multiply-adds would gain another 4-10 % but
# change every result (an engine-version change, not taken). Only the engine: Eigen in the
# optimizer would take other reduction orders at another vector width.
set(REGOCAL_ENGINE_ARCH "auto" CACHE STRING "-march of the engine: auto (x86-64-v3 where this machine has it, else x86-64-v2) or a -march value")
set(_engine_march "${REGOCAL_ENGINE_ARCH}")
if(_engine_march STREQUAL "auto")
  include(CheckCXXSourceRuns)
  check_cxx_source_runs("int main() { return __builtin_cpu_supports(\"x86-64-v3\") ? 0 : 1; }" REGOCAL_HOST_HAS_X86_64_V3)
  if(REGOCAL_HOST_HAS_X86_64_V3)
    set(_engine_march x86-64-v3)
  else()
    set(_engine_march x86-64-v2)
  endif()
endif()
message(STATUS "regocal engine: -march=${_engine_march} -ffp-contract=off")
target_compile_options(regocal_engine PRIVATE -march=${_engine_march} -ffp-contract=off)

# The engine's public face (docs/architecture.md): the Evaluator seam with the canonical form (and
# its replicates and concurrent batches), the
# config reader, the error types, Vec3 (a config field type) and the SVG plot writer. db/ and
# optimizer/ link this target, not regocal_engine: they compile against these headers only (the
# include view below holds nothing else) and get the engine's code at link time, without its
# compile flags (OpenMP) or definitions (the engine version is read from canonical forms).
# An API header includes only API headers (tests/check_layering.sh).
set(REGOCAL_ENGINE_API_HEADERS
    engine/core/errors.hpp
    engine/core/vec3.hpp
    engine/config/config_reader.hpp
    engine/evaluator/evaluator.hpp
    engine/evaluator/replicates.hpp
    engine/evaluator/concurrency.hpp
    engine/io/svg_plot.hpp)
set(REGOCAL_ENGINE_API_HEADERS ${REGOCAL_ENGINE_API_HEADERS} PARENT_SCOPE)
regocal_header_view(engine_api ENGINE_API_INCLUDE_DIR ${REGOCAL_ENGINE_API_HEADERS})
add_library(regocal_engine_api INTERFACE)
target_include_directories(regocal_engine_api INTERFACE ${ENGINE_API_INCLUDE_DIR})
target_link_libraries(regocal_engine_api INTERFACE nlohmann_json::nlohmann_json $<LINK_ONLY:regocal_engine>)
