# gasgrain_engine: the state, the step and its stages (engine/), the solvers (solvers/), and the
# I/O that surrounds them (engine/io/). Sources are globbed so that new stages need no edit here.
file(GLOB_RECURSE engine_sources CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/engine/*.cpp ${PROJECT_SOURCE_DIR}/solvers/*.cpp)
add_library(gasgrain_engine STATIC ${engine_sources})
target_include_directories(gasgrain_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gasgrain_engine
  PUBLIC TBB::tbb Eigen3::Eigen SuiteSparse::SuiteSparse fmt::fmt
  PRIVATE gasgrain_warnings tomlplusplus::tomlplusplus HDF5::HDF5 PNG::PNG)
target_compile_definitions(gasgrain_engine PUBLIC EIGEN_DONT_PARALLELIZE)
