// rtod_module.h - the entry point of one native board module.
//
// The core and its pybind11 glue (module.cpp) are compiled once per board;
// each firmware image adds a generated image_entry.cpp (firmware/build_id.py)
// that names the module and carries the image's identity, and calls
// rtod_module_create() from its PyInit_<name>.
#pragma once

#include <Python.h>

struct RtodImageInfo {
  const char* module_name;     // import name, e.g. "_romeo_ble"
  const char* image;           // firmware image, e.g. "romeo_ble"
  unsigned long firmware_id32;  // RTOD_FIRMWARE_ID: what the firmware reports
  const char* firmware_id;     // full SHA-256 (hex) of the firmware sources
  const char* module_hash;     // SHA-256 of firmware + core + build description
  const char* manifest;        // JSON: what the module was built from
};

PyObject* rtod_module_create(const RtodImageInfo* info);

#define RTOD_MODULE_ENTRY(name, info)                                                 \
  extern "C" __attribute__((visibility("default"))) PyObject* PyInit_##name(void) {  \
    return rtod_module_create(&(info));                                               \
  }
