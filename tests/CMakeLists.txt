find_package(GTest REQUIRED)
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(gasgrain_tests ${test_sources})
target_link_libraries(gasgrain_tests PRIVATE gasgrain_driver gasgrain_analysis SuiteSparse::SuiteSparse Eigen3::Eigen fmt::fmt GTest::gtest GTest::gtest_main
  gasgrain_warnings tomlplusplus::tomlplusplus HDF5::HDF5)
target_compile_definitions(gasgrain_tests PRIVATE GASGRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GASGRAIN_CLI="$<TARGET_FILE:gasgrain>")
add_dependencies(gasgrain_tests gasgrain)
include(GoogleTest)
gtest_discover_tests(gasgrain_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The layers of ARCHITECTURE.md, checked on the includes: the tree passes, and a wrong include (the
# contact solver including the World) is refused — the check can fail.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME Layers.IncludesFollowTheLayers
  COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tools/check-layers --root ${PROJECT_SOURCE_DIR})
add_test(NAME Layers.WrongIncludeIsRefused
  COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tools/check-layers --root ${PROJECT_SOURCE_DIR}
          --inject solvers/contact/gauss_seidel.hpp:engine/world.hpp)
set_tests_properties(Layers.WrongIncludeIsRefused PROPERTIES
  PASS_REGULAR_EXPRESSION "solvers may not include engine/world.hpp \\(engine\\)")

# The study tools' arithmetic (ensemble-accuracy's deviations in spreads, strip-balance's counts) on
# inputs with known answers; they run under the python that has Debian's numpy, h5py and scipy.
add_test(NAME Tools.StudyTools COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_study_tools.py)

# The distributed step under mpiexec on 1, 2 and 3 ranks (3 oversubscribed on a 2-core machine),
# where MPI was found (GASGRAIN_MPI). Allowed to run as root: CI runs as root in a container.
if(GASGRAIN_HAVE_MPI)
  add_executable(gasgrain_mpi_tests mpi/test_distributed.cpp)
  target_link_libraries(gasgrain_mpi_tests PRIVATE gasgrain_driver GTest::gtest fmt::fmt gasgrain_warnings)
  foreach(ranks 1 2 3)
    add_test(NAME Mpi.Distributed.Ranks${ranks}
      COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${ranks} --oversubscribe
              $<TARGET_FILE:gasgrain_mpi_tests> --gtest_brief=1)
    set_tests_properties(Mpi.Distributed.Ranks${ranks} PROPERTIES TIMEOUT 600 PROCESSORS ${ranks}
      ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
  endforeach()
  add_test(NAME Mpi.ResumeOnAnotherRankCount
    COMMAND ${PROJECT_SOURCE_DIR}/tests/mpi/resume_other_ranks.sh ${MPIEXEC_EXECUTABLE} $<TARGET_FILE:gasgrain>
            ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/compare-series)
  set_tests_properties(Mpi.ResumeOnAnotherRankCount PROPERTIES TIMEOUT 600 PROCESSORS 2
    ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
endif()
