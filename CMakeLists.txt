cmake_minimum_required(VERSION 3.22)
project(regocal VERSION 0.1.0 LANGUAGES CXX)

# Every cached DEM run records this string; bump it whenever the engine's physics or a
# default changes so that stale cache entries are never served (see db/run_store). A plain
# variable, not a CACHE one: an existing build tree must pick up a bump on its next configure.
# 0.2.0: `rolling_model` epsd / epsd2, stage wall times.
# 0.3.0: read-out: slope bands of tall heaps re-selected by radius with a 1.5-diameter toe, side cuts
#        half the base radius wide (docs/readout_accuracy.md).
# 0.4.0: the wear law counts the pin's rolling-resistance work (wear.count_rolling_work, default on);
#        new read-outs (angles_deg.surface_cone, column bulk density, pin work fractions, cof peak,
#        mass change between runs); gravity from the config in the fill; replicates; the repose
#        fidelities are d 1.6 mm (quick) and 1.0 mm (standard) from the noise/cost table.
# 0.5.0: the JKR contact radius by Halley's method from the warm start with an a-posteriori stop,
#        the JKR force at the root without a division or square root, the pair's effective mass in
#        one division (rounding-level changes; docs/benchmarks.md, "The JKR solve").
set(REGOCAL_ENGINE_VERSION "regocal-engine-0.5.0")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
add_compile_options(-Wall -Wextra -Wpedantic)
# GCC 12 reports std::string's operator+ as writing out of bounds (GCC PR 105651, fixed in GCC 13).
# The false positive lies inside libstdc++, where it is normally silenced as a system header, but
# GCC 12 loses that silence for code that came through a precompiled header (the targets'
# target_precompile_headers: checked on db/job_store.cpp, 3 warnings with the PCH, 0 without, also
# with `#pragma GCC system_header` around it). So its three forms are off for GCC 12 only.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-array-bounds -Wno-stringop-overflow -Wno-stringop-overread)
endif()
# The headers every target precompiles (parsed once per target, not once per file; tests/CMakeLists.txt
# and docs/benchmarks.md "Build time" say why); targets add their own heavy ones (Eigen, Catch2).
# Not httplib.h: in a precompiled header it breaks Eigen.
set(REGOCAL_PCH_HEADERS <nlohmann/json.hpp> <string> <vector>)
# No -ffast-math: reproducibility and IEEE semantics matter more than the last few percent.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG -march=x86-64-v2")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(Ceres REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Catch2 2 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# Optional: Open MPI (Debian openmpi-bin, libopenmpi-dev) for `mpirun -np N regocal ...`, the
# evaluation farm (service/common/mpi_farm.hpp, docs/scale_out.md). Without it the build is as
# before and a multi-rank launch is refused.
find_package(MPI COMPONENTS CXX)

enable_testing()
include(cmake/layering.cmake)

add_subdirectory(engine)
add_subdirectory(db)
add_subdirectory(optimizer)
add_subdirectory(service)
add_subdirectory(bench)
add_subdirectory(tests)
