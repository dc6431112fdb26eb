find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM bench_sources ${CMAKE_CURRENT_SOURCE_DIR}/mpi_step.cpp)
add_executable(gasgrain_bench ${bench_sources})
target_link_libraries(gasgrain_bench PRIVATE gasgrain_driver SuiteSparse::SuiteSparse fmt::fmt benchmark::benchmark gasgrain_warnings)
target_compile_definitions(gasgrain_bench PRIVATE GASGRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The distributed step on a stored state, run under mpirun (bench/README.md), where MPI was found.
if(GASGRAIN_HAVE_MPI)
  add_executable(gasgrain_mpi_bench mpi_step.cpp)
  target_link_libraries(gasgrain_mpi_bench PRIVATE gasgrain_driver fmt::fmt benchmark::benchmark gasgrain_warnings)
endif()
