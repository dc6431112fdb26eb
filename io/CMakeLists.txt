# gasgrain_io: everything that touches files — scene TOML, packing files, snapshots (HDF5 + XDMF),
# PNG frames, series.csv, checkpoints of a World, run directories, the project's JSON files — and the
# built-in scenes.
file(GLOB io_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gasgrain_io STATIC ${io_sources})
target_link_libraries(gasgrain_io
  PUBLIC gasgrain_engine
  PRIVATE gasgrain_warnings fmt::fmt tomlplusplus::tomlplusplus HDF5::HDF5 PNG::PNG)

# Built-in scenes: scenes/*.toml embedded as raw string literals in a generated source.
file(GLOB builtin_scene_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scenes/*.toml)
set(builtin_scenes_cpp ${CMAKE_CURRENT_BINARY_DIR}/builtin_scenes.cpp)
add_custom_command(OUTPUT ${builtin_scenes_cpp}
  COMMAND ${CMAKE_COMMAND} -DSCENE_DIR=${PROJECT_SOURCE_DIR}/scenes -DOUT=${builtin_scenes_cpp}
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedScenes.cmake
  DEPENDS ${builtin_scene_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedScenes.cmake
  COMMENT "Embedding built-in scenes" VERBATIM)
target_sources(gasgrain_io PRIVATE ${builtin_scenes_cpp})
