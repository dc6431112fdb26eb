# gasgrain_core: the shared types at the bottom of the layers (vectors, grains, contact rows and
# their layouts, scene settings and their checks, errors, solver statuses, the solver lists).
# It depends on nothing of the project; every other layer may use it (tools/check-layers).
file(GLOB core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gasgrain_core STATIC ${core_sources})
target_include_directories(gasgrain_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gasgrain_core PUBLIC TBB::tbb PRIVATE gasgrain_warnings fmt::fmt)
