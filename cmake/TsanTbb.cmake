# ThreadSanitizer and TBB (the tsan preset sets GASGRAIN_TSAN_TBB=ON).
#
# Debian's libtbb is not built with -fsanitize=thread, so TSan sees none of the synchronisation that
# happens inside it: every parallel_for then "races" with the thread that spawned it and with the
# thread that waits for it (446 reports on 30 steps of a small coupled scene). The inline TBB headers
# already mark TBB's happens-before edges for Intel's threading tools (call_itt_notify /
# call_itt_task_notify: "releasing" when a task is spawned, when a wait_context is released and at
# each tree-node join; "acquired" after a wait and at each join; "destroy" when a task's memory goes
# back to TBB's pool); with TBB_USE_PROFILING_TOOLS = 0 those calls are empty. This file builds a
# private copy of the headers in which they call __tsan_release / __tsan_acquire instead, and adds
# the acquires TBB does not mark: at the start of a spawned task's execute() (start_for, start_reduce,
# start_deterministic_reduce, parallel_invoke's function_invoker: the algorithms gasgrain uses), when
# a task's memory is taken from the pool, and an instrumented read of a wait_context's count after
# the wait. Nothing is suppressed;
# tests/tsan/tsan_canary.cpp checks both that a race inside a parallel_for is still reported and that
# a race-free one is not (tools/test-all runs it).
# Every patch must apply exactly, or configuring fails: a different TBB needs this file revisited.
find_path(GASGRAIN_TBB_INCLUDE oneapi/tbb/parallel_for.h REQUIRED)
set(gg_tbb_tsan ${CMAKE_BINARY_DIR}/tbb-tsan)
set(gg_tbb_patched profiling.h parallel_for.h parallel_reduce.h parallel_invoke.h detail/_task.h detail/_small_object_pool.h)
# The unpatched headers are copied as they are (timestamps kept); the patched ones are written only when
# their text changes, so that reconfiguring does not rebuild everything.
file(MAKE_DIRECTORY ${gg_tbb_tsan}/oneapi)
set(gg_exclude)
foreach(f IN LISTS gg_tbb_patched)
  get_filename_component(name ${f} NAME)
  list(APPEND gg_exclude PATTERN ${name} EXCLUDE)
  file(READ ${GASGRAIN_TBB_INCLUDE}/oneapi/tbb/${f} gg_text_${f})
endforeach()
file(COPY ${GASGRAIN_TBB_INCLUDE}/oneapi/tbb ${GASGRAIN_TBB_INCLUDE}/oneapi/tbb.h DESTINATION ${gg_tbb_tsan}/oneapi
     ${gg_exclude})
if(EXISTS ${GASGRAIN_TBB_INCLUDE}/tbb)
  file(COPY ${GASGRAIN_TBB_INCLUDE}/tbb DESTINATION ${gg_tbb_tsan})  # forwarding headers: "../oneapi/tbb/X.h"
endif()

# gg_tbb_patch(FILE FROM TO): replaces the one occurrence of FROM in the text of oneapi/tbb/FILE.
function(gg_tbb_patch file from to)
  set(text "${gg_text_${file}}")
  string(FIND "${text}" "${from}" first)
  string(FIND "${text}" "${from}" last REVERSE)
  if(first EQUAL -1 OR NOT first EQUAL last)
    message(FATAL_ERROR "cmake/TsanTbb.cmake: the text to patch is not found exactly once in oneapi/tbb/${file} "
                        "(another TBB version?): ${from}")
  endif()
  string(REPLACE "${from}" "${to}" text "${text}")
  set(gg_text_${file} "${text}" PARENT_SCOPE)
endfunction()

gg_tbb_patch(profiling.h
"    inline void call_itt_notify(notify_type /*t*/, void* /*ptr*/) {}

    inline void call_itt_task_notify(notify_type /*t*/, void* /*ptr*/) {}"
"    // gasgrain TSan build (cmake/TsanTbb.cmake): the threading-tools notifications as TSan edges.
    extern \"C\" void __tsan_acquire(void* addr);
    extern \"C\" void __tsan_release(void* addr);
    inline void gasgrain_tsan_notify(notify_type t, void* ptr) {
        if (t == acquired) __tsan_acquire(ptr);
        else if (t == releasing || t == destroy) __tsan_release(ptr);
    }
    inline void call_itt_notify(notify_type t, void* ptr) { gasgrain_tsan_notify(t, ptr); }

    inline void call_itt_task_notify(notify_type t, void* ptr) { gasgrain_tsan_notify(t, ptr); }")

# After a wait the runtime has read the count that the last task released, in uninstrumented code; read
# it again here, instrumented, so that TSan orders that task's fetch_add before what follows (the
# wait_context is on the waiting thread's stack, reused by the next loop).
gg_tbb_patch(detail/_task.h
"    void reserve(std::uint32_t delta = 1) {"
"    void gasgrain_tsan_acquire() const { (void)m_ref_count.load(std::memory_order_acquire); }  // gasgrain TSan build

    void reserve(std::uint32_t delta = 1) {")
gg_tbb_patch(detail/_task.h "    r1::execute_and_wait(t, t_ctx, wait_ctx, w_ctx);"
                            "    r1::execute_and_wait(t, t_ctx, wait_ctx, w_ctx);\n    wait_ctx.gasgrain_tsan_acquire();")
gg_tbb_patch(detail/_task.h "    r1::wait(wait_ctx, ctx);" "    r1::wait(wait_ctx, ctx);\n    wait_ctx.gasgrain_tsan_acquire();")

set(gg_acq "call_itt_task_notify(acquired, static_cast<task*>(this));  // gasgrain TSan build")
gg_tbb_patch(parallel_for.h
  "task* start_for<Range, Body, Partitioner>::execute(execution_data& ed) {"
  "task* start_for<Range, Body, Partitioner>::execute(execution_data& ed) {\n    ${gg_acq}")
gg_tbb_patch(parallel_reduce.h
  "task* start_reduce<Range,Body,Partitioner>::execute(execution_data& ed) {"
  "task* start_reduce<Range,Body,Partitioner>::execute(execution_data& ed) {\n    ${gg_acq}")
gg_tbb_patch(parallel_reduce.h
  "task* start_deterministic_reduce<Range,Body,Partitioner>::execute(execution_data& ed) {"
  "task* start_deterministic_reduce<Range,Body,Partitioner>::execute(execution_data& ed) {\n    ${gg_acq}")
gg_tbb_patch(parallel_invoke.h
  "    task* execute(execution_data& ed) override {\n        my_function();"
  "    task* execute(execution_data& ed) override {\n        ${gg_acq}\n        my_function();")
set(gg_alloc "\n        call_itt_task_notify(acquired, allocated_object);  // gasgrain TSan build: memory reused from the pool")
gg_tbb_patch(detail/_small_object_pool.h
  "void* allocated_object = r1::allocate(m_pool, sizeof(Type), ed);"
  "void* allocated_object = r1::allocate(m_pool, sizeof(Type), ed);${gg_alloc}")
gg_tbb_patch(detail/_small_object_pool.h
  "void* allocated_object = r1::allocate(m_pool, sizeof(Type));"
  "void* allocated_object = r1::allocate(m_pool, sizeof(Type));${gg_alloc}")

foreach(f IN LISTS gg_tbb_patched)
  set(out ${gg_tbb_tsan}/oneapi/tbb/${f})
  set(old "")
  if(EXISTS ${out})
    file(READ ${out} old)
  endif()
  if(NOT old STREQUAL "${gg_text_${f}}")
    file(WRITE ${out} "${gg_text_${f}}")
  endif()
endforeach()

# Ahead of /usr/include for every target of this build; the empty notifications are the ones patched.
include_directories(BEFORE SYSTEM ${gg_tbb_tsan})
add_compile_definitions(TBB_USE_PROFILING_TOOLS=0)
message(STATUS "TBB headers for ThreadSanitizer: ${gg_tbb_tsan} (cmake/TsanTbb.cmake)")
