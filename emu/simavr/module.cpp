// module.cpp - rtod_emu._simavr: one simavr Romeo per module copy, with the
// free functions of a native board module (emu/core/module.cpp) and the same
// C function table for the kernel (board_api.h), so a robot declaration can
// put it where the native Romeo was. rtod_emu.board.Board loads a private
// copy per board (the board is this copy's global) and calls load(elf).
//
// pybind11, not ctypes: the kernel takes boards as a PyCapsule holding the
// C table, and the Python side is rtod_emu.board.Board, which already calls
// a board module's free functions (run_until, take_pin_events, stats() as a
// dict, C++ exceptions as RuntimeError); this module is one more such board
// module, built by the same CMake with the same hand-written entry point
// (a private copy per board must not get pybind11's cached module).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <stdexcept>

#include "avr_board.h"
#include "board_api.h"
#include "drive_calls.h"
#include "rtod_build_id.h"

namespace py = pybind11;
using rtod::simavr::AvrBoard;

namespace {

std::unique_ptr<AvrBoard> g_board;

AvrBoard& board() {
  if (!g_board) throw std::runtime_error("simavr board: no ELF loaded (call load(elf, image) first)");
  return *g_board;
}

void check_port(int port) {
  if (port != 0) throw py::value_error("uart port " + std::to_string(port) + " out of range (the Romeo has port 0)");
}

void no_wifi() { throw std::runtime_error("board ROMEO has no WiFi"); }

// ------------------------------------------------------------------ C table
int api_run_until(int64_t t) { return board().run_until(t); }
int64_t api_now() { return g_board ? g_board->now() : 0; }
int64_t api_idle_until() { return api_now(); }   // no fast-forward: never idle past now
void api_set_peek(int64_t) {}
int64_t api_next_event() { return g_board ? g_board->next_event() : INT64_MAX; }
void api_set_watch(int pin, int on) { board().set_watch(pin, on != 0); }
void api_drive_pin(int pin, int64_t t, int level) { board().drive_pin(pin, t, level); }
int api_pending_outputs() { return g_board ? g_board->pending_outputs() : 0; }
size_t api_take_pin_events(RtodPinEvent* out, size_t cap) { return g_board ? g_board->take_pin_events(out, cap) : 0; }
uint32_t api_uart_baud(int port) { return (port == 0 && g_board) ? g_board->uart_baud() : 0; }
size_t api_uart_take_tx(int port, int64_t until, RtodTxByte* out, size_t cap) {
  return (port == 0 && g_board) ? g_board->uart_take_tx(until, out, cap) : 0;
}
void api_uart_inject(int port, const RtodTxByte* bytes, size_t n) {
  if (port == 0) board().uart_inject(bytes, n);
}
void api_udp_inject(int64_t, uint32_t, uint16_t, uint16_t, const uint8_t*, size_t) {}
int api_udp_take_one(int64_t*, uint16_t*, uint32_t*, uint16_t*, uint8_t*, size_t, size_t*) { return 0; }
void api_wifi_set_link(int) {}

const RtodBoardApi kApi = {RTOD_BOARD_API_VERSION, api_run_until, api_now, api_idle_until, api_set_peek,
                           api_next_event, api_set_watch, api_drive_pin, api_pending_outputs,
                           api_take_pin_events, api_uart_baud, api_uart_take_tx, api_uart_inject, api_udp_inject,
                           api_udp_take_one, api_wifi_set_link};

py::dict as_dict(const std::map<std::string, int64_t>& m) {
  py::dict d;
  for (const auto& kv : m) d[py::str(kv.first)] = kv.second;
  return d;
}

void init_module(py::module_& m) {
  m.doc() = "The Romeo BLE's AVR ELF on libsimavr (emu/simavr/avr_board.h), with a board module's functions.";
  m.attr("BOARD") = "ROMEO";
  m.attr("CORE") = "simavr";
  m.attr("NUM_PINS") = rtod::simavr::kNumPins;
  m.attr("NUM_UARTS") = 1;
  m.attr("MODULE_HASH") = RTOD_MODULE_HASH;
  m.attr("FREQUENCY_HZ") = rtod::simavr::kFrequency;

  m.def(
      "load", [](const std::string& elf, const std::string& image) { g_board = std::make_unique<AvrBoard>(elf, image); },
      py::arg("elf"), py::arg("image"), "Load the ELF on a fresh ATmega328P at 16 MHz (power-on reset).");
  m.def("run_until", [](int64_t t) { return board().run_until(t); }, py::arg("t_ns"),
        py::call_guard<py::gil_scoped_release>(),
        "Run whole instructions until the clock reaches t_ns. 0 = reached, 1 = a watched pin changed.");
  m.def("now_ns", [] { return board().now(); });
  m.def("cycles", [] { return board().cycle(); }, "The CPU's cycle count (may be a few cycles past now_ns()).");
  m.def("api", [] { return py::capsule((void*)&kApi, RTOD_BOARD_API_NAME); },
        "This board's C function table (emu/core/board_api.h) for the co-simulation kernel.");
  m.def("idle_until", [] { return board().now(); }, "now_ns(): the simavr tier has no fast-forward.");
  m.def("set_peek", [](int64_t) {}, py::arg("t_ns"), "No effect (no fast-forward).");
  m.def("set_watch", [](int pin, bool on) {
    if (pin < 0 || pin >= rtod::simavr::kNumPins) throw py::value_error("pin " + std::to_string(pin) + " out of range");
    board().set_watch(pin, on);
  }, py::arg("pin"), py::arg("on") = true);
  m.def("drive_analog", [](int pin, int value) { board().drive_analog(pin, value); }, py::arg("pin"),
        py::arg("value"), "What analogRead(pin) reads from now on (0..1023 at AVcc = 5 V).");
  m.def("pending_outputs", [] { return g_board ? g_board->pending_outputs() : 0; },
        "Bit 0: pin events; bit 1: UART TX bytes.");
  m.def("uart_baud", [](int port) {
    check_port(port);
    return board().uart_baud();
  }, py::arg("port"), "The baud UBRR0/U2X0 give (0 while neither TXEN0 nor RXEN0 is set).");
  // step, drive_pin, drive_pulse, take_pin_events, set_result_types: the
  // Python driving loop's calls, shared with the native core (drive_calls.h)
  if (rtod_drive::add(m.ptr(), &kApi, rtod::simavr::kNumPins, 1) < 0) throw py::error_already_set();
  m.def("pin_state", [](int pin) {
    auto s = board().pin_state(pin);
    return py::make_tuple(s.mode, s.out, s.pwm, s.in);
  }, py::arg("pin"));
  m.def("uart_inject", [](int port, const std::vector<std::pair<int64_t, int>>& bytes) {
    check_port(port);
    std::vector<RtodTxByte> v;
    for (const auto& tb : bytes) {
      if (tb.first < 0) throw py::value_error("negative time");
      v.push_back(RtodTxByte{tb.first, (uint8_t)(tb.second & 0xFF)});
    }
    board().uart_inject(v.data(), v.size());
  }, py::arg("port"), py::arg("bytes"));
  m.def("uart_take_tx", [](int port, int64_t until) {
    check_port(port);
    std::vector<RtodTxByte> buf(4096);
    py::list out;
    size_t k;
    while ((k = board().uart_take_tx(until, buf.data(), buf.size())) > 0) {
      for (size_t i = 0; i < k; i++) out.append(py::make_tuple(buf[i].t, (int)buf[i].b));
      if (k < buf.size()) break;
    }
    return out;
  }, py::arg("port"), py::arg("until_ns") = -1,
        "Bytes sent: (t_ns end of stop bit, byte); until_ns >= 0 returns only those ending by then.");
  m.def("uart_info", [](int port) {
    check_port(port);
    return as_dict(board().uart_info());
  }, py::arg("port"));
  m.def("stats", [] {
    py::dict d = as_dict(board().stats());
    d["crashed"] = board().crashed();
    d["crash"] = board().crash_text();
    d["fast_forward"] = false;
    return d;
  });
  m.def("set_pc_probes", [](const std::vector<uint32_t>& addrs) { board().set_pc_probes(addrs); },
        py::arg("byte_addresses"),
        "Record the cycle whenever the PC reaches one of these flash byte addresses (calibration; [] = off).");
  m.def("take_pc_hits", [] { return board().take_pc_hits(); }, "[(cycle, byte address)] since the last call.");
  m.def("set_obs_probes", [](const std::vector<uint32_t>& addrs) { board().set_obs_probes(addrs); },
        py::arg("byte_addresses"),
        "At these function entries record the argument registers r18..r25 and 8 bytes of SRAM at r24:r25 "
        "(decision margins, rtod_emu.decisions; [] = off).");
  m.def("take_obs_hits", [] {
    py::list out;
    for (const AvrBoard::ObsHit& h : board().take_obs_hits())
      out.append(py::make_tuple(h.cycle, h.addr, py::bytes((const char*)h.regs, 8), py::bytes((const char*)h.mem, 8)));
    return out;
  }, "[(cycle, byte address, r18..r25, SRAM[r24:r25..+8])] since the last call.");
  m.def("get_costs", [] { return py::dict(); }, "Empty: the simavr tier runs the instructions, it has no costs.");
  m.def("set_costs", [](py::dict costs) {
    if (py::len(costs)) throw std::runtime_error("the simavr tier has no call costs: it runs the AVR's instructions");
  }, py::arg("costs"));
  m.def("set_config", [](const std::map<std::string, int64_t>& cfg) {
    for (const auto& kv : cfg)
      if (kv.first != "fast_forward")   // accepted for a uniform interface: there is nothing to skip
        throw py::key_error("unknown config '" + kv.first + "' (the simavr board knows fast_forward only)");
  }, py::arg("config"));
  m.def("udp_inject", [](py::args, py::kwargs) { no_wifi(); });
  m.def("udp_take_tx", [] { no_wifi(); });
  m.def("wifi_set_link", [](py::args, py::kwargs) { no_wifi(); });
  m.def("wifi_info", [] { no_wifi(); });
}

// Entry point without PYBIND11_MODULE (its module cache would hand every
// private copy the first copy's module; emu/core/module.cpp does the same).
int exec_module(PyObject* pm) {
  try {
    pybind11::detail::ensure_internals();
    auto m = py::reinterpret_borrow<py::module_>(pm);
    init_module(m);
    return 0;
  }
  PYBIND11_CATCH_INIT_EXCEPTIONS
  return -1;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) PyObject* PyInit__simavr(void) {
  PYBIND11_CHECK_PYTHON_VERSION
  try {
    pybind11::detail::ensure_internals();
    static PyModuleDef_Slot slots[] = {{Py_mod_exec, reinterpret_cast<void*>(&exec_module)}, {0, nullptr}};
    static PyModuleDef def{PyModuleDef_HEAD_INIT, "_simavr", nullptr, 0, nullptr, slots, nullptr, nullptr, nullptr};
    return PyModuleDef_Init(&def);
  }
  PYBIND11_CATCH_INIT_EXCEPTIONS
  return nullptr;
}
