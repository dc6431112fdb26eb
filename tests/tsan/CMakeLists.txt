# The ThreadSanitizer canary (cmake/TsanTbb.cmake): built in the tsan preset only.
add_executable(gasgrain_tsan_canary tsan_canary.cpp)
target_link_libraries(gasgrain_tsan_canary PRIVATE TBB::tbb gasgrain_warnings)
