# spiking-rtod-rig: native board modules (scikit-build-core calls this; the
# rig's fast rebuild, rtod_link.native, configures it into build/native).
#
# Each firmware image = its sketch + the rtod_link library + the rig's
# Arduino core (emu/core), compiled natively into one pybind11 module
# installed as rtod_emu.<name>. The core is compiled once per board (an
# object library per board) and linked into every image of that board. Each
# image carries its identity (firmware/build_id.py): a generated
# rtod_build_id.h (RTOD_FIRMWARE_ID, reported by the firmware), a manifest
# <name>.manifest.json beside the module (what it was built from, checked
# by the rig before it loads the module) and the same manifest inside the
# module. An image whose .ino does not exist yet is skipped (with a message).
cmake_minimum_required(VERSION 3.18)
project(spiking_rtod_rig LANGUAGES C CXX)
# ccache as the compilers' launcher, when installed (build/ccache; tools/compiler_cache.cmake)
include("${CMAKE_CURRENT_SOURCE_DIR}/tools/compiler_cache.cmake")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS ON)          # gnu++17, as the Arduino builders
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
if(NOT pybind11_DIR)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
    OUTPUT_VARIABLE pybind11_DIR
    OUTPUT_STRIP_TRAILING_WHITESPACE
    RESULT_VARIABLE _pybind11_rc)
endif()
find_package(pybind11 CONFIG REQUIRED)

set(RTOD_SRC "${CMAKE_CURRENT_SOURCE_DIR}")
set(RTOD_CORE_DIR "${RTOD_SRC}/emu/core")
set(RTOD_LINK_DIR "${RTOD_SRC}/firmware/rtod_link/src")
set(RTOD_BUILD_ID "${RTOD_SRC}/firmware/build_id.py")
set(RTOD_SKETCH_PREP "${RTOD_SRC}/firmware/sketch_prep.py")
file(GLOB RTOD_CORE_SOURCES CONFIGURE_DEPENDS "${RTOD_CORE_DIR}/*.cpp")
file(GLOB RTOD_CORE_ESP32_SOURCES CONFIGURE_DEPENDS "${RTOD_CORE_DIR}/esp32/*.cpp")
file(GLOB_RECURSE RTOD_CORE_FILES CONFIGURE_DEPENDS "${RTOD_CORE_DIR}/*.h" "${RTOD_CORE_DIR}/*.cpp")

# The AVR core's portable sources, compiled from the installed arduino-core-avr
# (never copied into the tree; emu/core/README.md "The AVR core's portable
# sources"). firmware/build_id.py is the one place that knows where it is
# (and hashes its files into every native image's identity).
execute_process(
  COMMAND "${Python_EXECUTABLE}" "${RTOD_BUILD_ID}" --arduino-avr-dir
  OUTPUT_VARIABLE RTOD_ARDUINO_AVR
  OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _rtod_avr_rc)
set(RTOD_AVR_CORE "${RTOD_ARDUINO_AVR}/cores/arduino")
if(NOT _rtod_avr_rc EQUAL 0 OR NOT EXISTS "${RTOD_AVR_CORE}/WString.cpp")
  message(FATAL_ERROR "rtod: the AVR Arduino core is not installed at '${RTOD_ARDUINO_AVR}' "
          "(apt-get install arduino-core-avr, or set RTOD_ARDUINO_AVR)")
endif()
file(GLOB RTOD_AVR_FILES CONFIGURE_DEPENDS "${RTOD_AVR_CORE}/*.h" "${RTOD_AVR_CORE}/*.cpp")
# used as they are on both boards; IPAddress is the AVR one on the ROMEO only
# (the HUZZAH32 has arduino-esp32's API: emu/core/esp32)
set(RTOD_AVR_PORTABLE WString.cpp Print.cpp Stream.cpp WMath.cpp)
set(RTOD_AVR_PORTABLE_ROMEO IPAddress.cpp)
list(TRANSFORM RTOD_AVR_PORTABLE PREPEND "${RTOD_AVR_CORE}/")
list(TRANSFORM RTOD_AVR_PORTABLE_ROMEO PREPEND "${RTOD_AVR_CORE}/")
# they include the AVR "Arduino.h" beside them: the rig's comes first and its
# include guard (the same Arduino_h) keeps the AVR one out
set_source_files_properties(${RTOD_AVR_PORTABLE} ${RTOD_AVR_PORTABLE_ROMEO} PROPERTIES
  COMPILE_OPTIONS "-include;${RTOD_CORE_DIR}/Arduino.h")
# map() is the rig's (emu/core/avr_libc.cpp): WMath's divides by a zero input
# range, which traps on the host (SIGFPE ends the process) but not on the AVR
set_source_files_properties("${RTOD_AVR_CORE}/WMath.cpp" PROPERTIES COMPILE_DEFINITIONS "map=rtod_wmath_map_unused")
file(GLOB_RECURSE RTOD_LINK_SOURCES CONFIGURE_DEPENDS "${RTOD_LINK_DIR}/*.cpp" "${RTOD_LINK_DIR}/*.c")
file(GLOB_RECURSE RTOD_LINK_FILES CONFIGURE_DEPENDS "${RTOD_LINK_DIR}/*.h" "${RTOD_LINK_DIR}/*.cpp"
     "${RTOD_LINK_DIR}/*.c")

# -O2 after CMake's -O3; warnings visible (never errors) for firmware and core
set(RTOD_CXX_OPTIONS -O2 -Wall -Wextra -fvisibility=hidden -fvisibility-inlines-hidden)
# The firmware's heap and rand() go through emu/core/wrap.cpp (the
# fast-forward must see them); symbols bound at load (-z now), so the
# module's writable memory holds only program state.
set(RTOD_WRAPPED malloc calloc realloc free rand srand random srandom _Znwm _Znam _ZdlPv _ZdaPv _ZdlPvm _ZdaPvm)
# abort() and a failed assert() end the board, not the process (guard.cpp)
list(APPEND RTOD_WRAPPED abort __assert_fail)
# The link library's frame encoder and decoder and the Romeo's Drive::spike:
# the ROMEO timing model charges their AVR time (emu/core/timing.cpp).
list(APPEND RTOD_WRAPPED _ZN4rtod12encode_frameEhhPKhhPhm _ZN4rtod12FrameDecoder4pollEPNS_7MessageE
     _ZN5Drive5spikeEj)
# the binding layer's writable objects in a section of their own, which the
# fast-forward does not compare (emu/core/binding.ld)
set(RTOD_LINK_OPTIONS -Wl,-z,now "-Wl,-T,${RTOD_CORE_DIR}/binding.ld")
foreach(sym IN LISTS RTOD_WRAPPED)
  list(APPEND RTOD_LINK_OPTIONS "-Wl,--wrap=${sym}")
endforeach()

# The Arduino libraries (emu/core/libraries/README.md), ROMEO: the AVR core's
# own EEPROM (header only) and Wire (Wire.cpp on the rig's TWI driver), the
# rig's Servo and SPI. A static library, so an image links only what its
# sketch uses (the shipped sketches use none: their images are unchanged).
set(RTOD_AVR_LIBS "${RTOD_ARDUINO_AVR}/libraries")
file(GLOB RTOD_LIB_SOURCES CONFIGURE_DEPENDS "${RTOD_CORE_DIR}/libraries/*/*.cpp")
file(GLOB RTOD_LIB_DIRS LIST_DIRECTORIES true "${RTOD_CORE_DIR}/libraries/*")
list(FILTER RTOD_LIB_DIRS EXCLUDE REGEX "README")
set(RTOD_AVR_LIB_DIRS "${RTOD_AVR_LIBS}/EEPROM/src" "${RTOD_AVR_LIBS}/Wire/src")
set_source_files_properties("${RTOD_AVR_LIBS}/Wire/src/Wire.cpp" PROPERTIES
  COMPILE_OPTIONS "-include;${RTOD_CORE_DIR}/Arduino.h")
add_library(rtod_libs_ROMEO STATIC ${RTOD_LIB_SOURCES} "${RTOD_AVR_LIBS}/Wire/src/Wire.cpp")
target_include_directories(rtod_libs_ROMEO PRIVATE "${RTOD_CORE_DIR}" ${RTOD_LIB_DIRS})
target_compile_definitions(rtod_libs_ROMEO PRIVATE RTOD_NATIVE=1 ARDUINO=10819 RTOD_BOARD_ROMEO=1 ARDUINO_ARCH_AVR=1
                           ARDUINO_AVR_UNO=1 __AVR__=1 __AVR_ATmega328P__=1 __AVR_ARCH__=5 F_CPU=16000000L)
target_compile_options(rtod_libs_ROMEO PRIVATE ${RTOD_CXX_OPTIONS} "SHELL:-idirafter ${RTOD_AVR_CORE}"
                       "SHELL:-idirafter ${RTOD_AVR_LIBS}/EEPROM/src" "SHELL:-idirafter ${RTOD_AVR_LIBS}/Wire/src")
target_link_libraries(rtod_libs_ROMEO PRIVATE pybind11::headers)
set_target_properties(rtod_libs_ROMEO PROPERTIES CXX_VISIBILITY_PRESET hidden C_VISIBILITY_PRESET hidden)

# rtod_core_<BOARD>: the core (and the pybind11 glue) compiled once per board
function(rtod_board_core BOARD)
  if(BOARD STREQUAL "ROMEO")
    # the macros avr-gcc -mmcu=atmega328p and the Uno's boards.txt define
    set(defs RTOD_BOARD_ROMEO=1 ARDUINO_ARCH_AVR=1 ARDUINO_AVR_UNO=1 __AVR__=1 __AVR_ATmega328P__=1
        __AVR_ARCH__=5 F_CPU=16000000L)
  elseif(BOARD STREQUAL "HUZZAH32")
    # arduino-esp32's for the Feather ESP32 (boards.txt featheresp32)
    set(defs RTOD_BOARD_HUZZAH32=1 ARDUINO_ARCH_ESP32=1 ESP32=1 ARDUINO_FEATHER_ESP32=1 ESP_PLATFORM=1
        CONFIG_IDF_TARGET_ESP32=1 F_CPU=240000000L)
  else()
    message(FATAL_ERROR "rtod_board_core: unknown board '${BOARD}'")
  endif()
  # the AVR core's folder after the system headers (-idirafter): it has a
  # file named `new` that must not shadow the C++ library's <new>
  if(BOARD STREQUAL "ROMEO")
    set(incs "${RTOD_CORE_DIR}" "${RTOD_LINK_DIR}" ${RTOD_LIB_DIRS})
    set(srcs ${RTOD_CORE_SOURCES} ${RTOD_AVR_PORTABLE} ${RTOD_AVR_PORTABLE_ROMEO})
  else()
    set(incs "${RTOD_CORE_DIR}" "${RTOD_LINK_DIR}" "${RTOD_CORE_DIR}/esp32")
    set(srcs ${RTOD_CORE_SOURCES} ${RTOD_CORE_ESP32_SOURCES} ${RTOD_AVR_PORTABLE})
  endif()
  set(RTOD_BOARD_DEFS_${BOARD} ${defs} PARENT_SCOPE)
  set(RTOD_BOARD_INCS_${BOARD} ${incs} PARENT_SCOPE)
  add_library(rtod_core_${BOARD} OBJECT ${srcs})
  target_include_directories(rtod_core_${BOARD} PRIVATE ${incs})
  target_compile_options(rtod_core_${BOARD} PRIVATE "SHELL:-idirafter ${RTOD_AVR_CORE}")
  target_link_libraries(rtod_core_${BOARD} PRIVATE pybind11::module)
  target_compile_definitions(rtod_core_${BOARD} PRIVATE RTOD_NATIVE=1 ARDUINO=10819 ${defs})
  target_compile_options(rtod_core_${BOARD} PRIVATE ${RTOD_CXX_OPTIONS})
  set_target_properties(rtod_core_${BOARD} PROPERTIES CXX_VISIBILITY_PRESET hidden C_VISIBILITY_PRESET hidden)
endfunction()

rtod_board_core(ROMEO)
rtod_board_core(HUZZAH32)

# rtod_board_module(NAME SKETCH_DIR BOARD [DEFINES...])
#   BOARD: ROMEO or HUZZAH32. Builds rtod_emu.NAME (image = NAME without its
#   leading underscore) from SKETCH_DIR/*.ino (preprocessed as the Arduino
#   IDE does: firmware/sketch_prep.py), SKETCH_DIR/*.cpp|*.c, rtod_link/src
#   and the board's core.
function(rtod_board_module NAME SKETCH_DIR BOARD)
  get_filename_component(sketch_dir "${SKETCH_DIR}" ABSOLUTE BASE_DIR "${RTOD_SRC}")
  get_filename_component(sketch_name "${sketch_dir}" NAME)
  file(RELATIVE_PATH sketch_rel "${RTOD_SRC}" "${sketch_dir}")
  string(REGEX REPLACE "^_" "" image "${NAME}")
  set(main_ino "${sketch_dir}/${sketch_name}.ino")
  if(NOT EXISTS "${main_ino}")
    message(STATUS "rtod: ${NAME}: ${main_ino} does not exist yet - module skipped")
    return()
  endif()
  file(GLOB inos CONFIGURE_DEPENDS "${sketch_dir}/*.ino")
  list(REMOVE_ITEM inos "${main_ino}")
  list(SORT inos)
  set(ino_list "${main_ino}" ${inos})
  set(gen "${CMAKE_CURRENT_BINARY_DIR}/${NAME}")
  set(wrapper "${gen}/${sketch_name}.ino.cpp")
  file(GLOB sketch_sources CONFIGURE_DEPENDS "${sketch_dir}/*.cpp" "${sketch_dir}/*.c")
  file(GLOB sketch_files CONFIGURE_DEPENDS "${sketch_dir}/*.ino" "${sketch_dir}/*.h" "${sketch_dir}/*.hpp"
       "${sketch_dir}/*.cpp" "${sketch_dir}/*.c")
  # the sketch's src/ folder and the libraries it includes, as arduino-cli
  # finds them (rtod_emu.libraries writes this file for `rtod sketch`):
  # RTOD_SKETCH_LIB_ROOTS (hashed into the identity), _INCS, _SOURCES
  set(RTOD_SKETCH_LIB_ROOTS)
  set(RTOD_SKETCH_LIB_INCS)
  set(RTOD_SKETCH_LIB_SOURCES)
  if(EXISTS "${CMAKE_CURRENT_BINARY_DIR}/${NAME}.libraries.cmake")
    include("${CMAKE_CURRENT_BINARY_DIR}/${NAME}.libraries.cmake")
  endif()
  # a sibling sketch folder whose units this one uses (RTOD_SHARED_<NAME>,
  # set before the call: romeo_multi uses romeo_ble's), a library folder of it
  if(DEFINED RTOD_SHARED_${NAME})
    get_filename_component(shared_dir "${RTOD_SHARED_${NAME}}" ABSOLUTE BASE_DIR "${RTOD_SRC}")
    file(GLOB shared_sources CONFIGURE_DEPENDS "${shared_dir}/*.cpp" "${shared_dir}/*.c")
    list(APPEND RTOD_SKETCH_LIB_ROOTS "${shared_dir}")
    list(APPEND RTOD_SKETCH_LIB_INCS "${shared_dir}")
    list(APPEND RTOD_SKETCH_LIB_SOURCES ${shared_sources})
  endif()
  list(APPEND sketch_sources ${RTOD_SKETCH_LIB_SOURCES})
  foreach(d "${sketch_dir}/src" ${RTOD_SKETCH_LIB_ROOTS})
    file(GLOB_RECURSE lib_files CONFIGURE_DEPENDS "${d}/*.h" "${d}/*.hpp" "${d}/*.cpp" "${d}/*.c")
    list(APPEND sketch_files ${lib_files})
  endforeach()

  # identity: rtod_build_id.h, the module's entry point and its manifest
  set(id_args --tree "${RTOD_SRC}" --image "${image}" --sketch "${sketch_rel}" --board "${BOARD}")
  foreach(d IN LISTS ARGN)
    list(APPEND id_args --define "${d}")
  endforeach()
  foreach(d IN LISTS RTOD_SKETCH_LIB_ROOTS)
    list(APPEND id_args --library "${d}")
  endforeach()
  add_custom_command(
    OUTPUT "${gen}/rtod_build_id.h" "${gen}/image_entry.cpp" "${gen}/${NAME}.manifest.json"
    COMMAND "${Python_EXECUTABLE}" "${RTOD_BUILD_ID}" ${id_args} --module "${NAME}"
            --header "${gen}/rtod_build_id.h" --entry "${gen}/image_entry.cpp"
            --manifest "${gen}/${NAME}.manifest.json"
    DEPENDS ${sketch_files} ${RTOD_LINK_FILES} ${RTOD_CORE_FILES} ${RTOD_AVR_FILES} "${RTOD_SRC}/CMakeLists.txt"
            "${RTOD_BUILD_ID}" "${RTOD_SKETCH_PREP}"
    COMMENT "rtod: identity of ${image}"
    VERBATIM)

  # Generated <sketch>.ino.cpp as the Arduino IDE makes it (.ino files
  # concatenated main-first after Arduino.h, prototypes added):
  # firmware/sketch_prep.py, with the board's preprocessor flags
  set(prep_args --out "${wrapper}" --cxx "${CMAKE_CXX_COMPILER}" --idirafter "${RTOD_AVR_CORE}")
  if(BOARD STREQUAL "ROMEO")
    foreach(d IN LISTS RTOD_AVR_LIB_DIRS)
      list(APPEND prep_args --idirafter "${d}")
    endforeach()
  endif()
  foreach(d RTOD_NATIVE=1 ARDUINO=10819 ${RTOD_BOARD_DEFS_${BOARD}} ${ARGN})
    list(APPEND prep_args --define "${d}")
  endforeach()
  foreach(i "${gen}" ${RTOD_BOARD_INCS_${BOARD}} "${RTOD_LINK_DIR}" "${sketch_dir}" ${RTOD_SKETCH_LIB_INCS})
    list(APPEND prep_args --include "${i}")
  endforeach()
  add_custom_command(
    OUTPUT "${wrapper}"
    COMMAND "${Python_EXECUTABLE}" "${RTOD_SKETCH_PREP}" ${prep_args} ${ino_list}
    DEPENDS ${sketch_files} ${RTOD_LINK_FILES} ${RTOD_CORE_FILES} "${RTOD_SKETCH_PREP}" "${gen}/rtod_build_id.h"
    COMMENT "rtod: preprocessing ${sketch_name}.ino (${NAME})"
    VERBATIM)

  # NO_EXTRAS: no LTO (it tripled the link time for no measurable speed-up:
  # the hot path, rtod::charge_ns, is inline in rtod_core.h) and no strip.
  # A module of the sketch list (below) is built only when asked for by
  # name and never installed: a whole-tree build (pip install, the coverage
  # build) never compiles it, so its errors stay its own.
  set(excl)
  if(RTOD_MODULE_LISTED)
    set(excl EXCLUDE_FROM_ALL)
  endif()
  pybind11_add_module(${NAME} MODULE ${excl} NO_EXTRAS
    "${gen}/image_entry.cpp" "${wrapper}" ${sketch_sources} ${RTOD_LINK_SOURCES}
    $<TARGET_OBJECTS:rtod_core_${BOARD}>)
  target_include_directories(${NAME} PRIVATE "${gen}" ${RTOD_BOARD_INCS_${BOARD}} "${RTOD_LINK_DIR}" "${sketch_dir}"
                             ${RTOD_SKETCH_LIB_INCS})
  target_compile_definitions(${NAME} PRIVATE RTOD_NATIVE=1 ARDUINO=10819 ${RTOD_BOARD_DEFS_${BOARD}} ${ARGN})
  target_compile_options(${NAME} PRIVATE ${RTOD_CXX_OPTIONS} "SHELL:-idirafter ${RTOD_AVR_CORE}")
  if(BOARD STREQUAL "ROMEO")
    foreach(d IN LISTS RTOD_AVR_LIB_DIRS)
      target_compile_options(${NAME} PRIVATE "SHELL:-idirafter ${d}")
    endforeach()
    target_link_libraries(${NAME} PRIVATE rtod_libs_ROMEO)
  endif()
  target_link_options(${NAME} PRIVATE ${RTOD_LINK_OPTIONS})
  set_property(TARGET ${NAME} APPEND PROPERTY LINK_DEPENDS "${RTOD_CORE_DIR}/binding.ld")
  set_target_properties(${NAME} PROPERTIES CXX_VISIBILITY_PRESET hidden C_VISIBILITY_PRESET hidden)
  # the manifest goes beside the module only once the module is linked
  add_custom_command(TARGET ${NAME} POST_BUILD
    COMMAND "${CMAKE_COMMAND}" -E copy_if_different "${gen}/${NAME}.manifest.json"
            "$<TARGET_FILE_DIR:${NAME}>/${NAME}.manifest.json"
    VERBATIM)
  if(NOT RTOD_MODULE_LISTED)
    install(TARGETS ${NAME} LIBRARY DESTINATION rtod_emu)
    install(FILES "${gen}/${NAME}.manifest.json" DESTINATION rtod_emu)
  endif()
  message(STATUS "rtod: ${NAME}: ${BOARD} from ${sketch_dir}")
endfunction()

rtod_board_module(_romeo_ble firmware/romeo_ble ROMEO)
rtod_board_module(_romeo_ble_test firmware/romeo_ble ROMEO RTOD_TEST_BUILD=1)
rtod_board_module(_huzzah32 firmware/huzzah32 HUZZAH32)
# the three-sonar robot's Romeo (robots/tri_sonar.toml), on romeo_ble's units
set(RTOD_SHARED__romeo_multi firmware/romeo_ble)
rtod_board_module(_romeo_multi firmware/romeo_multi ROMEO)
# station mode, as a secrets.h with RTOD_WIFI_MODE RTOD_WIFI_STA would build it
rtod_board_module(_huzzah32_sta firmware/huzzah32 HUZZAH32 RTOD_WIFI_MODE=1)
# authenticated datagrams, as a secrets.h with RTOD_LINK_KEY would build it;
# the key is the rig's test key (not a secret: tests and `link.authenticated`
# scenarios give the host the same one, read from the image's manifest)
rtod_board_module(_huzzah32_auth firmware/huzzah32 HUZZAH32 "RTOD_LINK_KEY=\"rtod-rig-test-key-not-secret\"")
rtod_board_module(_core_probe emu/tests/sketches/core_probe ROMEO)
rtod_board_module(_core_probe32 emu/tests/sketches/core_probe HUZZAH32)
# Any sketch folder (rtod sketch build, rtod_emu.sketch; a firmware variant
# replayed against a recording, rtod_emu.native.build_variant): the folders
# the rig was asked to build, listed in the build folder (one
# rtod_board_module line each, rtod_emu.native.register_sketch), outside
# `all` and the install (RTOD_MODULE_LISTED). Created empty, so that CMake
# watches it and reconfigures when a folder is added.
set(RTOD_SKETCH_LIST "${CMAKE_CURRENT_BINARY_DIR}/rtod_sketches.cmake")
if(NOT EXISTS "${RTOD_SKETCH_LIST}")
  file(WRITE "${RTOD_SKETCH_LIST}" "")
endif()
set(RTOD_MODULE_LISTED ON)
include("${RTOD_SKETCH_LIST}")
unset(RTOD_MODULE_LISTED)

# The co-simulation kernel (emu/kernel): the robot side of the lockstep
# emulator in C++ (parts, nets, trace), an exact port of the Python models.
# Floating point as Python's: IEEE double, no FMA contraction. It links the
# link library for decoding frames into trace records, and carries a
# manifest like the images (rtod_link.native rebuilds it when stale).
set(RTOD_KERNEL_DIR "${RTOD_SRC}/emu/kernel")
file(GLOB RTOD_KERNEL_SOURCES CONFIGURE_DEPENDS "${RTOD_KERNEL_DIR}/*.cpp")
file(GLOB RTOD_KERNEL_FILES CONFIGURE_DEPENDS "${RTOD_KERNEL_DIR}/*.cpp" "${RTOD_KERNEL_DIR}/*.h")
# A native module that is not a firmware image (the kernel, the simavr
# board): its identity header and manifest from the files it is built from
# (firmware/build_id.py), the manifest copied beside the module and installed
# (into rtod_emu, or the package given after the name: rtod_link.native
# RIG_MODULES says the same).
function(rtod_identity NAME SKETCH BOARD)
  set(gen "${CMAKE_CURRENT_BINARY_DIR}/_${NAME}")
  add_custom_command(
    OUTPUT "${gen}/rtod_build_id.h" "${gen}/_${NAME}.manifest.json"
    COMMAND "${Python_EXECUTABLE}" "${RTOD_BUILD_ID}" --tree "${RTOD_SRC}" --image ${NAME} --sketch ${SKETCH}
            --board ${BOARD} --header "${gen}/rtod_build_id.h" --manifest "${gen}/_${NAME}.manifest.json"
    DEPENDS ${ARGN} ${RTOD_LINK_FILES} ${RTOD_CORE_FILES} "${RTOD_SRC}/CMakeLists.txt" "${RTOD_BUILD_ID}"
    COMMENT "rtod: identity of ${NAME}"
    VERBATIM)
endfunction()
function(rtod_identity_install NAME)
  set(gen "${CMAKE_CURRENT_BINARY_DIR}/_${NAME}")
  set(pkg rtod_emu)
  if(ARGC GREATER 1)
    set(pkg "${ARGV1}")
  endif()
  add_custom_command(TARGET _${NAME} POST_BUILD
    COMMAND "${CMAKE_COMMAND}" -E copy_if_different "${gen}/_${NAME}.manifest.json"
            "$<TARGET_FILE_DIR:_${NAME}>/_${NAME}.manifest.json"
    VERBATIM)
  install(TARGETS _${NAME} LIBRARY DESTINATION ${pkg})
  install(FILES "${gen}/_${NAME}.manifest.json" DESTINATION ${pkg})
endfunction()

set(kgen "${CMAKE_CURRENT_BINARY_DIR}/_kernel")
rtod_identity(kernel emu/kernel KERNEL ${RTOD_KERNEL_FILES})
pybind11_add_module(_kernel MODULE NO_EXTRAS ${RTOD_KERNEL_SOURCES} ${RTOD_LINK_SOURCES}
  "${kgen}/rtod_build_id.h")
target_include_directories(_kernel PRIVATE "${kgen}" "${RTOD_KERNEL_DIR}" "${RTOD_LINK_DIR}" "${RTOD_CORE_DIR}")
target_compile_options(_kernel PRIVATE -O2 -Wall -Wextra -ffp-contract=off -fno-fast-math)
rtod_identity_install(kernel)

# rtod_host.pynn's tick path (host/pynn_kernel): the LIF neuron update and
# the static synapses' delivery, an exact port of the engine's numpy path
# (which stays as the oracle). IEEE double as numpy: no FMA contraction.
# Loaded like the kernel (rtod_link.native.load_rig_module("pynn"): rebuilt
# when stale), installed as rtod_host._pynn (the host's, not the emulator's).
set(RTOD_PYNN_DIR "${RTOD_SRC}/host/pynn_kernel")
file(GLOB RTOD_PYNN_FILES CONFIGURE_DEPENDS "${RTOD_PYNN_DIR}/*.cpp" "${RTOD_PYNN_DIR}/*.h")
rtod_identity(pynn host/pynn_kernel PYNN ${RTOD_PYNN_FILES})
pybind11_add_module(_pynn MODULE NO_EXTRAS "${RTOD_PYNN_DIR}/pynn_kernel.cpp"
  "${CMAKE_CURRENT_BINARY_DIR}/_pynn/rtod_build_id.h")
# the identity header is included (MODULE_HASH): a new identity relinks the
# module, so the manifest beside it (POST_BUILD) is never older than the build
target_include_directories(_pynn PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/_pynn")
target_compile_options(_pynn PRIVATE -O2 -Wall -Wextra -ffp-contract=off -fno-fast-math)
set_target_properties(_pynn PROPERTIES CXX_VISIBILITY_PRESET hidden)
rtod_identity_install(pynn rtod_host)

# The real-binary tier (emu/simavr): the Romeo's AVR ELF on libsimavr
# (Debian simavr + libsimavr-dev + libelf-dev) behind the board interface,
# one module copy per board like the firmware images. Skipped, with a
# message, on a machine without libsimavr; it carries a manifest like the
# kernel (rtod_link.native rebuilds it when stale).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(SIMAVR IMPORTED_TARGET simavr)
endif()
if(SIMAVR_FOUND)
  set(RTOD_SIMAVR_DIR "${RTOD_SRC}/emu/simavr")
  file(GLOB RTOD_SIMAVR_SOURCES CONFIGURE_DEPENDS "${RTOD_SIMAVR_DIR}/*.cpp")
  file(GLOB RTOD_SIMAVR_FILES CONFIGURE_DEPENDS "${RTOD_SIMAVR_DIR}/*.cpp" "${RTOD_SIMAVR_DIR}/*.h")
  set(sgen "${CMAKE_CURRENT_BINARY_DIR}/_simavr")
  rtod_identity(simavr emu/simavr SIMAVR ${RTOD_SIMAVR_FILES})
  pybind11_add_module(_simavr MODULE NO_EXTRAS ${RTOD_SIMAVR_SOURCES} "${sgen}/rtod_build_id.h")
  target_include_directories(_simavr PRIVATE "${sgen}" "${RTOD_SIMAVR_DIR}" "${RTOD_CORE_DIR}")
  target_link_libraries(_simavr PRIVATE PkgConfig::SIMAVR elf)
  target_compile_options(_simavr PRIVATE -O2 -Wall -Wextra)
  set_target_properties(_simavr PROPERTIES CXX_VISIBILITY_PRESET hidden C_VISIBILITY_PRESET hidden)
  rtod_identity_install(simavr)
  message(STATUS "rtod: _simavr: libsimavr ${SIMAVR_VERSION}")
else()
  message(STATUS "rtod: _simavr: libsimavr not found (apt-get install libsimavr-dev libelf-dev pkg-config) - skipped")
endif()

# The emulator reads pins and constants from the sketches' config.h
# (rtod_emu.firmware_config); a non-editable install has no checkout beside
# it, so the headers go next to the native modules.
install(FILES firmware/romeo_ble/config.h DESTINATION rtod_emu/fwconfig RENAME romeo_ble.h)
install(FILES firmware/huzzah32/config.h DESTINATION rtod_emu/fwconfig RENAME huzzah32.h)
install(FILES firmware/romeo_multi/config.h DESTINATION rtod_emu/fwconfig RENAME romeo_multi.h)

# Coverage build (gcov): rtod_link.native configures build/coverage with
# RTOD_COVERAGE=ON when the rig runs with RTOD_COVERAGE=1 (`make coverage`);
# the normal build never has it. tools/rtod_tools/coverage/README.md
option(RTOD_COVERAGE "gcov instrumentation of every native module (build/coverage)" OFF)
if(RTOD_COVERAGE)
  include("${RTOD_SRC}/tools/rtod_tools/coverage/coverage.cmake")
endif()

# Sanitizer build (`make test-asan`): rtod_link.native configures build/asan
# with RTOD_SANITIZE=ON when the rig runs with RTOD_SANITIZE=1. Every native
# module (both cores, the kernel) with AddressSanitizer and UBSan; a report
# aborts (no recovery), so a run with reports cannot pass. -O1 (after the
# Release flags, so it wins) and -g1 (line tables: a report's stack names
# function, file and line): the compile of the instrumented sources at -O2
# with full debug info took 2.5x the CPU (emu/kernel/neuron.cpp 47.7 s vs
# 19.0 s; docs/ci.md), and -O1 is the level ASan's authors recommend.
option(RTOD_SANITIZE "AddressSanitizer + UBSan in every native module (build/asan)" OFF)
if(RTOD_SANITIZE)
  set(_rtod_san -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -O1 -g1)
  get_property(_rtod_san_targets DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t IN LISTS _rtod_san_targets)
    get_target_property(_type ${t} TYPE)
    if(_type STREQUAL "OBJECT_LIBRARY" OR _type STREQUAL "STATIC_LIBRARY")
      target_compile_options(${t} PRIVATE ${_rtod_san})
    elseif(_type STREQUAL "MODULE_LIBRARY" OR _type STREQUAL "SHARED_LIBRARY")
      target_compile_options(${t} PRIVATE ${_rtod_san})
      target_link_options(${t} PRIVATE -fsanitize=address,undefined)
    endif()
  endforeach()
  message(STATUS "rtod: sanitizer build (ASan + UBSan) of: ${_rtod_san_targets}")
endif()
