# Coverage build of the native modules (tools/rtod_tools/coverage):
# included at the end of the root CMakeLists.txt when RTOD_COVERAGE is ON,
# which rtod_link.native does for the build folder build/coverage only
# (RTOD_COVERAGE=1), so the normal build in build/native never carries it.
#
# Every target gets gcov instrumentation at -O0 (appended after the targets'
# own -O2, so it wins; -O0 keeps lines and branches as written), without
# debug info: gcov reads its lines and branches from the .gcno notes, not
# from DWARF, and -g cost a fifth of the build's CPU (a small tree's ROMEO
# core, romeo_ble and PyNN tick: 54.3 -> 43.5 s; docs/ci.md). The counters
# go to their own output section (counters.ld, one section per counter array
# with -fdata-sections): the idle-pass fast-forward (emu/core/ff.cpp) leaves
# [__rtod_gcov_counters_start, __rtod_gcov_counters_end) out of the memory
# it compares, otherwise every loop() pass would look busy (its counters
# change) and a coverage run would step every pass.
set(_rtod_cov_dir "${CMAKE_CURRENT_LIST_DIR}")
set(_rtod_cov_compile -O0 --coverage -fdata-sections)
# -u: link gcov's dump and reset (exported) so runtime.py can call them per test
set(_rtod_cov_link --coverage "-Wl,-T,${_rtod_cov_dir}/counters.ld" -Wl,-u,__gcov_dump -Wl,-u,__gcov_reset)
get_property(_rtod_cov_targets DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" PROPERTY BUILDSYSTEM_TARGETS)
foreach(t IN LISTS _rtod_cov_targets)
  get_target_property(_type ${t} TYPE)
  if(_type STREQUAL "OBJECT_LIBRARY")
    target_compile_options(${t} PRIVATE ${_rtod_cov_compile})
  elseif(_type STREQUAL "MODULE_LIBRARY" OR _type STREQUAL "SHARED_LIBRARY")
    target_compile_options(${t} PRIVATE ${_rtod_cov_compile})
    target_link_options(${t} PRIVATE ${_rtod_cov_link})
    set_property(TARGET ${t} APPEND PROPERTY LINK_DEPENDS "${_rtod_cov_dir}/counters.ld")
  endif()
endforeach()
message(STATUS "rtod: coverage build (gcov, -O0) of: ${_rtod_cov_targets}")
