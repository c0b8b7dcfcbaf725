# One Catch2 binary per room (tests mirror the rooms); every TEST_CASE becomes its own CTest test.
include(Catch)
set(engine_LIB regocal_engine)
set(db_LIB regocal_db)
set(optimizer_LIB regocal_optimizer)
set(service_LIB regocal_service)
# CTest starts the costliest tests first under -j. Its cost data keys on a test's name up to the
# first space (ours have spaces), so it learns nothing: each room gets a cost instead, highest for
# the optimizer's (its engine twins and diagnosis matrices run 2-5 min), so those start at once
# rather than last, when they would run alone on one core.
set(optimizer_COST 100)
set(engine_COST 50)
set(service_COST 20)
set(db_COST 1)
# Build time (CI's budget, docs/benchmarks.md "Build time"): Catch2's main (~30 s of compiler)
# is compiled once for the four binaries, Catch2 and nlohmann-json (2 and 3-6 s per file) are
# parsed once per binary through a precompiled header instead of once per test file, and the test
# files are compiled at -O1: -O3 doubled their compile time (golden_forces_test.cpp 15 s against 7 s)
# while the work they drive runs in the libraries, which stay at -O3.
add_library(regocal_catch_main OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/catch_main.cpp)
target_link_libraries(regocal_catch_main PRIVATE Catch2::Catch2)
foreach(room engine db optimizer service)
  file(GLOB_RECURSE ROOM_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${room}/*_test.cpp)
  if(ROOM_TESTS)
    add_executable(test_${room} $<TARGET_OBJECTS:regocal_catch_main> ${ROOM_TESTS})
    target_precompile_headers(test_${room} PRIVATE ${REGOCAL_PCH_HEADERS} <catch2/catch.hpp>)
    target_compile_options(test_${room} PRIVATE -O1)
    # Tests may reach into their room's internals (tests/<room>/...), so they see the whole tree.
    target_include_directories(test_${room} PRIVATE ${PROJECT_SOURCE_DIR})
    target_link_libraries(test_${room} PRIVATE ${${room}_LIB} Catch2::Catch2)
    target_compile_definitions(test_${room} PRIVATE REGOCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    catch_discover_tests(test_${room} TEST_PREFIX "${room}: " PROPERTIES TIMEOUT 900 COST ${${room}_COST})
  endif()
endforeach()
# Service tests that drive the command line as a user does (regocal calibrate --simulant ...).
target_compile_definitions(test_service PRIVATE REGOCAL_BINARY="$<TARGET_FILE:regocal>")
add_dependencies(test_service regocal)

# The rooms' layering (docs/architecture.md): every include of the product's sources follows it,
# and the include views that make the compiler enforce it for db/ and optimizer/ hold what they
# should (cmake/layering.cmake).
add_test(NAME "layering: every include follows the rooms (docs/architecture.md)"
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.sh ${PROJECT_SOURCE_DIR} ${REGOCAL_ENGINE_API_HEADERS})
add_test(NAME "layering: the engine API is closed and db/, optimizer/ cannot reach engine internals"
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_include_views.sh ${CMAKE_CXX_COMPILER} ${REGOCAL_INCLUDE_VIEWS}
                 "$<TARGET_PROPERTY:nlohmann_json::nlohmann_json,INTERFACE_INCLUDE_DIRECTORIES>" ${REGOCAL_ENGINE_API_HEADERS})

# The web page of `regocal serve` in headless Chromium (skipped, exit 77, where chromium is absent).
add_test(NAME "service: the web page in headless Chromium lists runs, shows a finished job's plots and refuses an action without the token"
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/service/web_test.sh $<TARGET_FILE:regocal> ${CMAKE_BINARY_DIR}/web_test_output)
set_tests_properties("service: the web page in headless Chromium lists runs, shows a finished job's plots and refuses an action without the token"
                     PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)

# The MPI evaluation farm under mpirun: 3 ranks give a single process's calibration bitwise, and a
# killed worker does not end the job (skipped, exit 77, without mpirun or in a build without MPI).
add_test(NAME "service: mpirun -np 3 calibrates bitwise as one process, stores each run once, and survives a killed worker rank"
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/service/mpi_farm_test.sh $<TARGET_FILE:regocal>)
set_tests_properties("service: mpirun -np 3 calibrates bitwise as one process, stores each run once, and survives a killed worker rank"
                     PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180)
