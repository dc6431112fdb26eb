# gasgrain_engine: the state (World), the composed step and its stages, contact detection, the
# gas phase, initial grains. It never reads a file, prints or parses a flag.
file(GLOB_RECURSE engine_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gasgrain_engine STATIC ${engine_sources})
target_link_libraries(gasgrain_engine
  PUBLIC gasgrain_core gasgrain_solvers
  PRIVATE gasgrain_warnings fmt::fmt Eigen3::Eigen SuiteSparse::SuiteSparse)
# Nothing reads errno: without it std::sqrt is one instruction, with no branch to a libm call for a
# negative argument (the contact detection's inner loop). Results are unchanged.
target_compile_options(gasgrain_engine PRIVATE -fno-math-errno)
# The detection's row kernel and the solve stage inline solveRow and friends: same rule as the solvers.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/contacts.cpp ${CMAKE_CURRENT_SOURCE_DIR}/step.cpp
  PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
