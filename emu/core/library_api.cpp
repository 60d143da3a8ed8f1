// library_api.cpp - the libraries' board-side models (library_state.h): their
// state, the board timer for them, and their Python API (rtod_emu.board).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string.h>

#include "library_state.h"
#include "rtod_core.h"

namespace py = pybind11;

namespace rtod {

LibState lib RTOD_CORE_OBJECT RTOD_CORE_PRIVATE;

EepromModel::EepromModel() { memset(mem, 0xFF, sizeof(mem)); }

void push_event(uint64_t t, Event&& e);   // core.cpp

void schedule_call(uint64_t t, void (*fn)(int, int), int a, int b) {
  Event e;
  e.type = EV_CALL;
  e.fn = fn;
  e.a = a;
  e.b = b;
  push_event(t, std::move(e));
}

}  // namespace rtod

using namespace rtod;

static I2cDevice& device(int addr) {
  I2cDevice* d = lib.i2c.find((uint8_t)addr);
  if (!d) throw py::key_error("no I2C device at address " + std::to_string(addr));
  return *d;
}

void rtod_library_api(py::module_& m) {
  m.def("eeprom_get", [] { return py::bytes((const char*)lib.eeprom.mem, EepromModel::kSize); },
        "The EEPROM cells (1024 bytes; erased cells are 0xFF).");
  m.def(
      "eeprom_set",
      [](py::bytes data) {
        std::string s = data;
        if (s.size() > EepromModel::kSize)
          throw py::value_error("EEPROM data longer than " + std::to_string(EepromModel::kSize) + " bytes");
        memset(lib.eeprom.mem, 0xFF, EepromModel::kSize);
        memcpy(lib.eeprom.mem, s.data(), s.size());
        g.ff.epoch++;
      },
      py::arg("data"), "Set the EEPROM cells (shorter data: the rest erased, 0xFF).");
  m.def("eeprom_info", [] {
    py::dict d;
    d["size"] = EepromModel::kSize;
    d["reads"] = lib.eeprom.reads;
    d["writes"] = lib.eeprom.writes;
    d["busy_until_ns"] = lib.eeprom.busy_until;
    return d;
  });
  m.def(
      "i2c_attach",
      [](int addr, py::bytes regs) {
        if (addr < 0 || addr > 127) throw py::value_error("I2C address must be 0..127");
        std::string s = regs;
        if (s.empty() || s.size() > 65536) throw py::value_error("an I2C register map holds 1..65536 bytes");
        if (lib.i2c.find((uint8_t)addr)) throw py::value_error("an I2C device is already at that address");
        I2cDevice d;
        d.addr = (uint8_t)addr;
        d.regs.assign(s.begin(), s.end());
        lib.i2c.devices.push_back(std::move(d));
        g.ff.epoch++;
      },
      py::arg("addr"), py::arg("regs"), "Put a register-map device on the I2C bus (the map's initial bytes).");
  m.def(
      "i2c_regs", [](int addr) { const I2cDevice& d = device(addr); return py::bytes((const char*)d.regs.data(), d.regs.size()); },
      py::arg("addr"), "A device's registers now.");
  m.def(
      "i2c_set_regs",
      [](int addr, int offset, py::bytes data) {
        I2cDevice& d = device(addr);
        std::string s = data;
        if (offset < 0 || (size_t)offset + s.size() > d.regs.size()) throw py::value_error("outside the register map");
        memcpy(d.regs.data() + offset, s.data(), s.size());
        g.ff.epoch++;
      },
      py::arg("addr"), py::arg("offset"), py::arg("data"), "Change registers (a sensor's new reading).");
  m.def("i2c_info", [] {
    py::dict d;
    d["clock_hz"] = lib.i2c.clock_hz;
    d["transactions"] = lib.i2c.transactions;
    d["nacks"] = lib.i2c.nacks;
    py::dict devs;
    for (const auto& x : lib.i2c.devices) {
      py::dict e;
      e["reads"] = x.reads;
      e["writes"] = x.writes;
      e["ptr"] = x.ptr;
      devs[py::int_(x.addr)] = e;
    }
    d["devices"] = devs;
    return d;
  });
  m.def(
      "spi_queue_miso",
      [](py::bytes data) {
        std::string s = data;
        for (char c : s) lib.spi.miso.push_back((uint8_t)c);
        g.ff.epoch++;
      },
      py::arg("data"), "Bytes the SPI device answers with, one per transfer (none queued: MISO = MOSI).");
  m.def("spi_take_mosi", [] {
    py::bytes out((const char*)lib.spi.mosi_log.data(), lib.spi.mosi_log.size());
    lib.spi.mosi_log.clear();
    return out;
  }, "Bytes the master sent since the last call.");
}
