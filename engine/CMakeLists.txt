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
# Nothing reads errno: without it std::sqrt is one instruction, with no branch to a libm call for a
# negative argument (the contact detection's inner loop). Results are unchanged.
target_compile_options(gasgrain_engine PRIVATE -fno-math-errno)

# Built-in scenes: scenes/*.toml embedded as raw string literals in a generated source.
file(GLOB builtin_scene_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scenes/*.toml)
set(builtin_scenes_cpp ${CMAKE_CURRENT_BINARY_DIR}/builtin_scenes.cpp)
add_custom_command(OUTPUT ${builtin_scenes_cpp}
  COMMAND ${CMAKE_COMMAND} -DSCENE_DIR=${PROJECT_SOURCE_DIR}/scenes -DOUT=${builtin_scenes_cpp}
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedScenes.cmake
  DEPENDS ${builtin_scene_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedScenes.cmake
  COMMENT "Embedding built-in scenes" VERBATIM)
target_sources(gasgrain_engine PRIVATE ${builtin_scenes_cpp})
