# The run driver (the run loop, its outputs plan, progress and summary, the packing cache), the
# analysis library (it reads runs' outputs) and the gasgrain CLI.
file(GLOB driver_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/driver/*.cpp)
if(NOT GASGRAIN_HAVE_MPI)
  list(REMOVE_ITEM driver_sources ${CMAKE_CURRENT_SOURCE_DIR}/driver/distributed_run.cpp)
endif()
add_library(gasgrain_driver STATIC ${driver_sources})
target_link_libraries(gasgrain_driver PUBLIC gasgrain_io PRIVATE gasgrain_warnings fmt::fmt)
if(GASGRAIN_HAVE_MPI)
  target_link_libraries(gasgrain_driver PUBLIC gasgrain_parallel)
  target_compile_definitions(gasgrain_driver PUBLIC GASGRAIN_HAVE_MPI=1)
endif()

file(GLOB analysis_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/analysis/*.cpp)
add_library(gasgrain_analysis STATIC ${analysis_sources})
target_link_libraries(gasgrain_analysis PUBLIC gasgrain_core PkgConfig::FFTW3
  PRIVATE gasgrain_warnings fmt::fmt HDF5::HDF5 tomlplusplus::tomlplusplus)
# `gasgrain analyze --plots` finds tools/plots here unless $GASGRAIN_PLOTS_DIR says otherwise.
target_compile_definitions(gasgrain_analysis PRIVATE GASGRAIN_PLOTS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/plots")

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gasgrain/*.cpp)
add_executable(gasgrain ${cli_sources})
target_link_libraries(gasgrain PRIVATE gasgrain_driver gasgrain_analysis CLI11::CLI11 fmt::fmt gasgrain_warnings)
