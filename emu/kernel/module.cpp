// module.cpp - rtod_emu._kernel: the co-simulation kernel's Python module.
#include <pybind11/pybind11.h>

#include "kernel.h"

PYBIND11_MODULE(_kernel, m) {
  m.doc() = "The spiking-rtod rig's co-simulation kernel (emu/kernel): parts, nets, trace.";
  rtod::kernel::bind_rng(m);
  rtod::kernel::bind_channels(m);
  rtod::kernel::bind_hcsr04(m);
  rtod::kernel::bind_echo_replay(m);
  rtod::kernel::bind_motors(m);
  rtod::kernel::bind_world(m);
  rtod::kernel::bind_host_beats(m);
  rtod::kernel::bind_robot(m);
  rtod::kernel::bind_neuron(m);
}
