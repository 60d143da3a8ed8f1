// rng.cpp - (to be written)
#include <pybind11/pybind11.h>

#include "kernel.h"

namespace rtod {
namespace kernel {
void bind_rng(pybind11::module_&) {}
}  // namespace kernel
}  // namespace rtod
