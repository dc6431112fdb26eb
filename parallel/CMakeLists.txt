# gasgrain_parallel: the distributed step on MPI ranks (strips of the cell, ghosts, migration, the
# coloured sweep across ranks). Built only when MPI is found; nothing else depends on it.
add_library(gasgrain_parallel STATIC rank_comm.cpp distributed_world.cpp)
target_link_libraries(gasgrain_parallel
  PUBLIC gasgrain_engine
  PRIVATE gasgrain_warnings fmt::fmt MPI::MPI_CXX TBB::tbb)
target_compile_options(gasgrain_parallel PRIVATE -ffp-contract=off)  # the step's arithmetic as in one process
