# gasgrain_solvers: contact and pressure solvers. They see only core: rows, layouts, settings and
# statuses in, impulses, velocities and pressures out.
file(GLOB_RECURSE solver_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gasgrain_solvers STATIC ${solver_sources})
target_link_libraries(gasgrain_solvers
  PUBLIC gasgrain_core TBB::tbb Eigen3::Eigen
  PRIVATE gasgrain_warnings SuiteSparse::SuiteSparse)
target_compile_definitions(gasgrain_solvers PUBLIC EIGEN_DONT_PARALLELIZE)
# The scalar and the AVX2 sweep kernels give the same bits only if neither fuses a*b + c: with
# -march=native (GASGRAIN_NATIVE) or a target("avx2,fma") GCC would contract them. Off for the
# contact solvers, whatever the target.
file(GLOB contact_solver_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/contact/*.cpp)
set_source_files_properties(${contact_solver_sources} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

# gas.solver = "petsc" (CG + BoomerAMG, across the ranks of a distributed run) where PETSc was found.
if(GASGRAIN_HAVE_PETSC)
  target_link_libraries(gasgrain_solvers PRIVATE PkgConfig::PETSC MPI::MPI_CXX)
  target_compile_definitions(gasgrain_solvers PRIVATE GASGRAIN_HAVE_PETSC=1)
endif()
