# Surrogate (GP), design of experiments, acquisition, calibration loop, Ceres fits, diagnosis.
file(GLOB_RECURSE OPT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(OPT_SOURCES)
  add_library(regocal_optimizer STATIC ${OPT_SOURCES})
  target_precompile_headers(regocal_optimizer PRIVATE ${REGOCAL_PCH_HEADERS} <Eigen/Dense>)
  set(_scope PUBLIC)
else()
  add_library(regocal_optimizer INTERFACE)
  set(_scope INTERFACE)
endif()
# Sees its own room and the engine API only (cmake/layering.cmake).
regocal_room_view(optimizer OPT_INCLUDE_DIR)
target_include_directories(regocal_optimizer ${_scope} ${OPT_INCLUDE_DIR})
target_link_libraries(regocal_optimizer ${_scope} regocal_engine_api Eigen3::Eigen NLopt::nlopt Ceres::ceres)
