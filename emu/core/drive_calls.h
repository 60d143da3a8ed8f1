// drive_calls.h - the calls a Python driving loop makes per step, shared by
// both board modules (module.cpp here, emu/simavr/module.cpp): `step` (run to
// a horizon or the next watched pin change, then take the pin events and a
// port's TX bytes, in one call), `drive_pin`, `drive_pulse`,
// `take_pin_events`, and `set_result_types`.
//
// Why not pybind11 like the rest of the module: a Python-driven board
// (rtod_emu.board.Board: `rtod conformance`, `rtod sketch run`,
// bench_firmware.py) makes these calls several times per simulated
// millisecond, where pybind11's dispatch, a Python wrapper per call and a
// NamedTuple built in Python per pin event cost more than the firmware's own
// step. Here they are METH_FASTCALL functions over the board's C table
// (board_api.h: the same operations the kernel calls), and their records are
// built as the Board's own NamedTuple types (PinEvent, Step: tuple
// subclasses, given once by set_result_types) straight from C; without
// set_result_types they are plain tuples, as the pybind11 functions gave.
//
// Include in one translation unit per module (its state is per module copy,
// like the board's), then call rtod_drive::add(module, api, pins, uarts).
#pragma once

#include <Python.h>

#include <exception>
#include <new>
#include <string>

#include "board_api.h"

namespace rtod_drive {

namespace {

struct State {
  const RtodBoardApi* api = nullptr;
  int num_pins = 0, num_uarts = 0;
  PyTypeObject* pin_event = nullptr;   // board.PinEvent, or null: plain tuples
  PyTypeObject* step = nullptr;        // board.Step, or null: plain tuples
};
State g_drive;

// ------------------------------------------------------------------ arguments
// a time or a width: what int() makes of it (the Board's wrappers took int(t))
// (PyLong_AsLong: 64 bits here, and cheaper than PyLong_AsLongLong, which
// converts every int of more than 30 bits, i.e. any time past 1 s, through
// a byte array)
static_assert(sizeof(long) == sizeof(int64_t), "long is 64 bits (LP64)");
bool arg_ns(PyObject* o, int64_t* out) {
  long v;
  if (PyLong_Check(o)) {
    v = PyLong_AsLong(o);
  } else {
    PyObject* i = PyNumber_Long(o);
    if (!i) return false;
    v = PyLong_AsLong(i);
    Py_DECREF(i);
  }
  if (v == -1 && PyErr_Occurred()) return false;
  *out = (int64_t)v;
  return true;
}

bool arg_time(PyObject* o, int64_t* out) {
  if (!arg_ns(o, out)) return false;
  if (*out < 0) {
    PyErr_SetString(PyExc_ValueError, "negative time");
    return false;
  }
  return true;
}

// an integer index (a pin, a port): ints and what has __index__, not floats
bool arg_index(PyObject* o, long* out) {
  PyObject* i = PyNumber_Index(o);
  if (!i) return false;
  *out = PyLong_AsLong(i);
  Py_DECREF(i);
  return !(*out == -1 && PyErr_Occurred());
}

bool arg_pin(PyObject* o, int* pin) {
  long p;
  if (!arg_index(o, &p)) return false;
  if (p < 0 || p >= g_drive.num_pins) {
    PyErr_Format(PyExc_ValueError, "pin %ld out of range", p);
    return false;
  }
  *pin = (int)p;
  return true;
}

bool nargs_ok(const char* name, Py_ssize_t n, Py_ssize_t lo, Py_ssize_t hi) {
  if (n >= lo && n <= hi) return true;
  PyErr_Format(PyExc_TypeError, "%s() takes %zd to %zd positional arguments (%zd given)", name, lo, hi, n);
  return false;
}

// a board call that may throw (the firmware crashed, the simavr board has no
// ELF): the C++ exception as the Python one pybind11 would have raised
bool call_failed(const std::exception_ptr& ep) {
  if (!ep) return false;
  try {
    std::rethrow_exception(ep);
  } catch (const std::bad_alloc&) {
    PyErr_NoMemory();
  } catch (const std::exception& e) {
    PyErr_SetString(PyExc_RuntimeError, e.what());
  } catch (...) {
    PyErr_SetString(PyExc_RuntimeError, "unknown C++ exception in the board");
  }
  return true;
}

template <class F>
bool guarded(F&& f) {
  std::exception_ptr ep;
  try {
    f();
  } catch (...) {
    ep = std::current_exception();
  }
  return !call_failed(ep);
}

// ------------------------------------------------------------------ records
PyObject* record(PyTypeObject* type, Py_ssize_t n) {
  // a tuple subclass with no fields of its own (a NamedTuple): the tuple's
  // layout, so PyTuple_SET_ITEM fills it (as tuple.__new__ for a subtype does)
  return type ? type->tp_alloc(type, n) : PyTuple_New(n);
}

PyObject* pin_event(const RtodPinEvent& e) {
  PyObject* r = record(g_drive.pin_event, 4);
  if (!r) return nullptr;
  PyObject* items[4] = {PyLong_FromLong((long)e.t), PyLong_FromLong(e.pin), PyLong_FromLong(e.kind),
                        PyLong_FromLong(e.value)};
  for (int i = 0; i < 4; i++) {
    if (!items[i]) {
      for (int j = 0; j < 4; j++) Py_XDECREF(items[j]);
      Py_DECREF(r);
      return nullptr;
    }
  }
  for (int i = 0; i < 4; i++) PyTuple_SET_ITEM(r, i, items[i]);
  return r;
}

PyObject* take_pin_events_list() {
  PyObject* out = PyList_New(0);
  if (!out) return nullptr;
  RtodPinEvent buf[256];
  for (;;) {
    size_t n = g_drive.api->take_pin_events(buf, 256);
    for (size_t i = 0; i < n; i++) {
      PyObject* e = pin_event(buf[i]);
      if (!e || PyList_Append(out, e) < 0) {
        Py_XDECREF(e);
        Py_DECREF(out);
        return nullptr;
      }
      Py_DECREF(e);
    }
    if (n < 256) return out;
  }
}

PyObject* take_tx_bytes(int port) {
  std::string data;
  RtodTxByte buf[256];
  for (;;) {
    size_t n = g_drive.api->uart_take_tx(port, -1, buf, 256);
    for (size_t i = 0; i < n; i++) data.push_back((char)buf[i].b);
    if (n < 256) break;
  }
  return PyBytes_FromStringAndSize(data.data(), (Py_ssize_t)data.size());
}

bool set_type(PyObject* o, PyTypeObject** slot, const char* what) {
  if (o == Py_None) {
    Py_XDECREF(*slot);
    *slot = nullptr;
    return true;
  }
  if (!PyType_Check(o) || !PyType_IsSubtype((PyTypeObject*)o, &PyTuple_Type) ||
      ((PyTypeObject*)o)->tp_basicsize != PyTuple_Type.tp_basicsize ||
      ((PyTypeObject*)o)->tp_itemsize != PyTuple_Type.tp_itemsize) {
    PyErr_Format(PyExc_TypeError, "%s must be a tuple subclass without fields of its own (a NamedTuple)", what);
    return false;
  }
  Py_INCREF(o);
  Py_XDECREF(*slot);
  *slot = (PyTypeObject*)o;
  return true;
}

// ------------------------------------------------------------------ the functions
PyObject* py_set_result_types(PyObject*, PyObject* const* args, Py_ssize_t n) {
  if (!nargs_ok("set_result_types", n, 2, 2)) return nullptr;
  if (!set_type(args[0], &g_drive.pin_event, "pin_event") || !set_type(args[1], &g_drive.step, "step"))
    return nullptr;
  Py_RETURN_NONE;
}

PyObject* py_step(PyObject*, PyObject* const* args, Py_ssize_t n) {
  if (!nargs_ok("step", n, 1, 2)) return nullptr;
  int64_t t;
  if (!arg_time(args[0], &t)) return nullptr;
  long port = -1;
  if (n == 2 && !arg_index(args[1], &port)) return nullptr;
  if (port < -1 || port >= g_drive.num_uarts) {
    PyErr_Format(PyExc_ValueError, "uart port %ld out of range", port);
    return nullptr;
  }
  int stopped = 0;
  std::exception_ptr ep;
  Py_BEGIN_ALLOW_THREADS
  try {
    stopped = g_drive.api->run_until(t);
  } catch (...) {
    ep = std::current_exception();
  }
  Py_END_ALLOW_THREADS
  if (call_failed(ep)) return nullptr;
  PyObject* now = PyLong_FromLong((long)g_drive.api->now());
  PyObject* events = now ? take_pin_events_list() : nullptr;
  PyObject* tx = events ? (port >= 0 ? take_tx_bytes((int)port) : PyBytes_FromStringAndSize(nullptr, 0)) : nullptr;
  PyObject* r = tx ? record(g_drive.step, 4) : nullptr;
  if (!r) {
    Py_XDECREF(now);
    Py_XDECREF(events);
    Py_XDECREF(tx);
    return nullptr;
  }
  PyObject* st = stopped ? Py_True : Py_False;
  Py_INCREF(st);
  PyTuple_SET_ITEM(r, 0, now);
  PyTuple_SET_ITEM(r, 1, st);
  PyTuple_SET_ITEM(r, 2, events);
  PyTuple_SET_ITEM(r, 3, tx);
  return r;
}

PyObject* py_take_pin_events(PyObject*, PyObject* const*, Py_ssize_t n) {
  if (!nargs_ok("take_pin_events", n, 0, 0)) return nullptr;
  return take_pin_events_list();
}

PyObject* py_drive_pin(PyObject*, PyObject* const* args, Py_ssize_t n) {
  if (!nargs_ok("drive_pin", n, 3, 3)) return nullptr;
  int pin;
  int64_t t;
  if (!arg_pin(args[0], &pin) || !arg_time(args[1], &t)) return nullptr;
  int level = PyObject_IsTrue(args[2]);
  if (level < 0) return nullptr;
  if (!guarded([&] { g_drive.api->drive_pin(pin, t, level); })) return nullptr;
  Py_RETURN_NONE;
}

PyObject* py_drive_pulse(PyObject*, PyObject* const* args, Py_ssize_t n) {
  if (!nargs_ok("drive_pulse", n, 3, 4)) return nullptr;
  int pin;
  int64_t t, width;
  if (!arg_pin(args[0], &pin) || !arg_time(args[1], &t) || !arg_ns(args[2], &width)) return nullptr;
  int level = 1;
  if (n == 4 && (level = PyObject_IsTrue(args[3])) < 0) return nullptr;
  if (t + width < 0) {
    PyErr_SetString(PyExc_ValueError, "negative time");
    return nullptr;
  }
  if (!guarded([&] {
        g_drive.api->drive_pin(pin, t, level);
        g_drive.api->drive_pin(pin, t + width, !level);
      }))
    return nullptr;
  Py_RETURN_NONE;
}

PyMethodDef g_methods[] = {
    {"step", (PyCFunction)(void (*)(void))py_step, METH_FASTCALL,
     "step(t_ns, uart_port=-1) -> (now_ns, stopped, pin_events, uart_tx): run_until(t_ns), then "
     "take_pin_events() and the port's TX bytes (all committed ones, as bytes; b'' for port -1), in one call."},
    {"take_pin_events", (PyCFunction)(void (*)(void))py_take_pin_events, METH_FASTCALL,
     "take_pin_events() -> [(t_ns, pin, kind, value)]: output changes since the last call (the first of "
     "set_result_types' types, when set)."},
    {"drive_pin", (PyCFunction)(void (*)(void))py_drive_pin, METH_FASTCALL,
     "drive_pin(pin, t_ns, level): an external edge on an input pin at t_ns (level: truthy = HIGH)."},
    {"drive_pulse", (PyCFunction)(void (*)(void))py_drive_pulse, METH_FASTCALL,
     "drive_pulse(pin, t_ns, width_ns, level=1): two edges, to level at t_ns and back at t_ns + width_ns."},
    {"set_result_types", (PyCFunction)(void (*)(void))py_set_result_types, METH_FASTCALL,
     "set_result_types(pin_event, step): the NamedTuple types (or None: plain tuples) take_pin_events and "
     "step build their records as (rtod_emu.board.PinEvent, rtod_emu.board.Step)."},
    {nullptr, nullptr, 0, nullptr}};

}  // namespace

// the functions above on module m, over this module's board table
inline int add(PyObject* m, const RtodBoardApi* api, int num_pins, int num_uarts) {
  g_drive.api = api;
  g_drive.num_pins = num_pins;
  g_drive.num_uarts = num_uarts;
  return PyModule_AddFunctions(m, g_methods);
}

}  // namespace rtod_drive
