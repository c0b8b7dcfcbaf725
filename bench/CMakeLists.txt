# Benchmarks: timings live here and in docs/benchmarks.md, never in tests.
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(BENCH_SOURCES)
  add_executable(regocal_bench ${BENCH_SOURCES})
  target_link_libraries(regocal_bench PRIVATE regocal_engine)
endif()
