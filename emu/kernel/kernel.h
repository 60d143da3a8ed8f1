// kernel.h - shared types of the rig's co-simulation kernel (emu/kernel).
//
// The kernel is the robot side of the lockstep emulator in C++: the two
// boards (native modules driven through their C table, board_api.h), the
// parts between and around them (spike line, UART channels, HC-SR04, motor
// tracker, the arena world), the nets that connect their ports, and the
// event trace. Every part here is an exact port of its Python model in
// emu/rtod_emu/models: same arithmetic (IEEE double, libm, no FMA
// contraction), same random draws (PyRandom is CPython's Mersenne Twister
// and random() / getrandbits() / randbelow() / gauss()), so that a run gives
// the same event trace either way (emu/tests/test_kernel_*.py compare them).
// Time is integer nanoseconds (int64_t).
#pragma once

#include <stdint.h>

#include <optional>
#include <string>
#include <vector>

namespace pybind11 {
class module_;
}

namespace rtod {
namespace kernel {

struct TimedByte {
  int64_t t;   // end of the stop bit
  uint8_t b;
};

struct Edge {
  int64_t t;
  int level;   // 0 / 1
};

// What a distance source sees at an instant: the nearest reflecting surface.
struct Echo {
  double distance_m;
  double incidence_deg;
};

// HC-SR04 distance source (the world, a synthetic profile, or a Python
// callable): std::nullopt = nothing in range.
class DistanceSource {
 public:
  virtual ~DistanceSource() {}
  virtual std::optional<Echo> at(int64_t t_ns) = 0;
};

// pybind11 bindings of each unit (one function per file, called by module.cpp)
void bind_rng(pybind11::module_& m);
void bind_channels(pybind11::module_& m);
void bind_hcsr04(pybind11::module_& m);
void bind_echo_replay(pybind11::module_& m);
void bind_motors(pybind11::module_& m);
void bind_world(pybind11::module_& m);
void bind_host_beats(pybind11::module_& m);
void bind_robot(pybind11::module_& m);
void bind_neuron(pybind11::module_& m);

}  // namespace kernel
}  // namespace rtod
