# The analysis library (outside the engine: it reads runs' outputs) and the gasgrain CLI.
file(GLOB analysis_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/analysis/*.cpp)
add_library(gasgrain_analysis STATIC ${analysis_sources})
target_include_directories(gasgrain_analysis PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gasgrain_analysis PUBLIC gasgrain_engine PkgConfig::FFTW3
  PRIVATE gasgrain_warnings HDF5::HDF5 tomlplusplus::tomlplusplus)
# `gasgrain analyze --plots` finds tools/plots here unless $GASGRAIN_PLOTS_DIR says otherwise.
target_compile_definitions(gasgrain_analysis PRIVATE GASGRAIN_PLOTS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/plots")

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gasgrain/*.cpp)
add_executable(gasgrain ${cli_sources})
target_link_libraries(gasgrain PRIVATE gasgrain_engine gasgrain_analysis CLI11::CLI11 gasgrain_warnings)
