find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM bench_sources ${CMAKE_CURRENT_SOURCE_DIR}/mpi_step.cpp ${CMAKE_CURRENT_SOURCE_DIR}/siconos_lcp.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/error_bound.cpp)
add_executable(gasgrain_bench ${bench_sources})
target_link_libraries(gasgrain_bench PRIVATE gasgrain_driver SuiteSparse::SuiteSparse fmt::fmt benchmark::benchmark gasgrain_warnings)
target_compile_definitions(gasgrain_bench PRIVATE GASGRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# How far the contact error bounds the velocity error on the stored states (docs/STUDIES.md).
add_executable(gasgrain_error_bound error_bound.cpp)
target_link_libraries(gasgrain_error_bound PRIVATE gasgrain_driver fmt::fmt gasgrain_warnings)

# The distributed step on a stored state, run under mpirun (bench/README.md), where MPI was found.
if(GASGRAIN_HAVE_MPI)
  add_executable(gasgrain_mpi_bench mpi_step.cpp)
  target_link_libraries(gasgrain_mpi_bench PRIVATE gasgrain_driver fmt::fmt benchmark::benchmark gasgrain_warnings)
endif()

# Siconos's LCP solvers against the engine's on the stored states (bench/README.md), where Debian's
# libsiconos-numerics-dev is installed: a comparison, not a dependency of any scene. Found by hand:
# the package's CMake config needs the rest of Siconos and sets C++11.
find_path(SICONOS_NUMERICS_INCLUDE_DIR LinearComplementarityProblem.h PATH_SUFFIXES siconos/numerics)
find_library(SICONOS_NUMERICS_LIBRARY siconos_numerics)
if(SICONOS_NUMERICS_INCLUDE_DIR AND SICONOS_NUMERICS_LIBRARY)
  add_executable(gasgrain_siconos siconos_lcp.cpp)
  target_include_directories(gasgrain_siconos SYSTEM PRIVATE ${SICONOS_NUMERICS_INCLUDE_DIR} ${SICONOS_NUMERICS_INCLUDE_DIR}/..)
  target_link_libraries(gasgrain_siconos PRIVATE gasgrain_driver fmt::fmt benchmark::benchmark ${SICONOS_NUMERICS_LIBRARY} gasgrain_warnings)
  # libfclib-dev: gasgrain_siconos --fclib writes the problems in the Friction Contact Library's format.
  find_path(FCLIB_INCLUDE_DIR fclib.h)
  find_library(FCLIB_LIBRARY fclib)
  if(FCLIB_INCLUDE_DIR AND FCLIB_LIBRARY)
    target_include_directories(gasgrain_siconos SYSTEM PRIVATE ${FCLIB_INCLUDE_DIR})
    target_link_libraries(gasgrain_siconos PRIVATE ${FCLIB_LIBRARY})
    target_compile_definitions(gasgrain_siconos PRIVATE GASGRAIN_HAVE_FCLIB)
    message(STATUS "gasgrain: fclib export (gasgrain_siconos --fclib): ${FCLIB_LIBRARY}")
  endif()
endif()
message(STATUS "gasgrain: Siconos LCP comparison (gasgrain_siconos): ${SICONOS_NUMERICS_LIBRARY}")

