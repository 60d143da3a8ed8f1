# The compiler cache of the native builds (ccache, when it is installed;
# tools/setup.sh installs it): included by the root CMakeLists.txt before any
# target. A compile with the same preprocessed source and flags as one done
# before -- setup's build, then the same modules built again in a test's copy
# of the tree (emu/tests/test_native_guard.py) or after `rm -rf build/native`
# -- takes the object from the cache instead of running the compiler. It never
# changes what is built: a changed source, header or flag is a new key (a
# MAX_HITS edit recompiles the sketch, and every file including its
# rtod_build_id.h).
#
# Where: build/ccache of the tree that is built (so a fresh clone starts
# empty, and `make clean` or `rm -rf build/ccache` clears it); CCACHE_DIR in
# the configure step's environment puts it elsewhere (the tests point a copy
# of the tree at the checkout's cache); RTOD_CCACHE=0 at configure turns it
# off. `ccache -d build/ccache -s` prints its hits and misses.
#
# The normal build (build/native) sets base_dir to the tree: absolute paths
# inside it are hashed, and given to the compiler, relative to the build
# folder, so a copy at another path gets the same keys; the compiler's
# messages still name absolute paths (absolute_paths_in_stderr). It has no
# debug info (Release), so the folder is not in its objects. The gcov and
# sanitizer builds keep absolute paths and their own folder in the key (their
# objects record where they were built: the .gcda paths, the debug info), so
# they hit only their own earlier builds.
find_program(RTOD_CCACHE_PROGRAM ccache)
if(RTOD_CCACHE_PROGRAM AND NOT "$ENV{RTOD_CCACHE}" STREQUAL "0")
  if(DEFINED ENV{CCACHE_DIR} AND NOT "$ENV{CCACHE_DIR}" STREQUAL "")
    set(_rtod_ccache_dir "$ENV{CCACHE_DIR}")
  else()
    set(_rtod_ccache_dir "${CMAKE_CURRENT_SOURCE_DIR}/build/ccache")
  endif()
  # 1 GB bounds it (ccache drops the oldest): setup plus a make test leave ~75 MB
  set(_rtod_ccache_env CCACHE_DIR=${_rtod_ccache_dir} CCACHE_MAXSIZE=1G)
  if(NOT RTOD_COVERAGE AND NOT RTOD_SANITIZE)
    list(APPEND _rtod_ccache_env CCACHE_BASEDIR=${CMAKE_CURRENT_SOURCE_DIR} CCACHE_ABSSTDERR=1)
  endif()
  # ccache hashes the compiler's name as well as its binary, and the same
  # g++ goes by several: setup's build (scikit-build-core) configures with
  # sysconfig's CC/CXX (gcc, g++), rtod_link.native's folders (a test's copy
  # of the tree, a fresh build/native) with CMake's default (cc, c++),
  # symlinks to the same gcc-12. Named apart, no object of one was a hit in
  # the other (a fresh clone's MAX_HITS copy compiled the ROMEO core again:
  # 37 s of CPU); CCACHE_COMPILER names the binary itself in both.
  foreach(_lang C CXX)
    get_filename_component(_rtod_real_compiler "${CMAKE_${_lang}_COMPILER}" REALPATH)
    set(CMAKE_${_lang}_COMPILER_LAUNCHER "${CMAKE_COMMAND}" -E env ${_rtod_ccache_env}
        CCACHE_COMPILER=${_rtod_real_compiler} "${RTOD_CCACHE_PROGRAM}")
  endforeach()
  message(STATUS "rtod: compiler cache ${RTOD_CCACHE_PROGRAM} in ${_rtod_ccache_dir}")
endif()
