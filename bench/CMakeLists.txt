# Benchmarks: timings live here and in docs/benchmarks.md, never in tests.
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The JKR solve's random sweep is a program of its own (docs/benchmarks.md, "The JKR solve").
list(REMOVE_ITEM BENCH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/jkr_solve_sweep.cpp)
add_executable(jkr_solve_sweep jkr_solve_sweep.cpp)
target_include_directories(jkr_solve_sweep PRIVATE ${PROJECT_SOURCE_DIR})
if(BENCH_SOURCES)
  add_executable(regocal_bench ${BENCH_SOURCES})
  target_link_libraries(regocal_bench PRIVATE regocal_engine)
endif()
