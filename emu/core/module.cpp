// module.cpp - pybind11 glue: one board per extension module, free functions
// only (no py::class_), so fresh copies of the module can be loaded side by
// side (see emu/rtod_emu/board.py). Compiled once per board; the image's
// generated entry point (rtod_module.h) names the module.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cstring>

#include "board_api.h"
#include "drive_calls.h"
#include "rtod_core.h"
#include "rtod_module.h"

namespace py = pybind11;

namespace rtod {
int run_until(uint64_t t);
static int run_until_api(int64_t t) { return run_until(t < 0 ? 0 : (uint64_t)t); }
void push_event(uint64_t t, Event&& e);
#if defined(RTOD_BOARD_HUZZAH32)
void wifi_set_link(bool up, const std::string& ip, int status);
int wifi_status();
uint32_t board_ip();
bool sta_connected();
bool ap_up();
#endif
}  // namespace rtod

using namespace rtod;

// ------------------------------------------------------------------ C table
// board_api.h: the same operations as the Python functions below, for the
// kernel. Each copy of this module has its own table, pointing into itself.
namespace {

int64_t api_now() { return (int64_t)g.now; }
int64_t api_idle_until() { return (int64_t)ff_idle_until(); }
void api_set_peek(int64_t t) { g.ff.peek_until = t < 0 ? 0 : (uint64_t)t; }
int64_t api_next_event() { return g.next_event_t == kNever ? INT64_MAX : (int64_t)g.next_event_t; }
void api_set_watch(int pin, int on) {
  if (pin < 0 || pin >= kNumPins) return;
  g.pins[pin].watch = on != 0;
  g.ff.epoch++;
}
uint64_t api_time(int64_t t, uint64_t& late) {
  uint64_t tt = t < 0 ? 0 : (uint64_t)t;
  if (tt < g.now) {
    late++;
    tt = g.now;
  }
  return tt;
}
void api_drive_pin(int pin, int64_t t, int level) {
  if (pin < 0 || pin >= kNumPins) return;
  Event e;
  e.type = EV_EDGE;
  e.a = pin;
  e.b = level ? 1 : 0;
  push_event(api_time(t, g.st.late_edges), std::move(e));
}
int api_pending_outputs() {
  int mask = g.pin_events.empty() ? 0 : 1;
  for (int port = 0; port < kNumUarts; port++)
    if (!g.uarts[port].tx_log.empty()) mask |= 2 << port;
#if defined(RTOD_BOARD_HUZZAH32)
  if (!g.wifi.tx_log.empty()) mask |= 0x100;
#endif
  return mask;
}
size_t api_take_pin_events(RtodPinEvent* out, size_t cap) {
  size_t n = std::min(cap, g.pin_events.size());
  for (size_t i = 0; i < n; i++) {
    const PinEvent& e = g.pin_events[i];
    out[i] = RtodPinEvent{(int64_t)e.t, e.pin, e.kind, e.value};
  }
  g.pin_events.erase(g.pin_events.begin(), g.pin_events.begin() + (long)n);
  return n;
}
uint32_t api_uart_baud(int port) { return (port >= 0 && port < kNumUarts) ? g.uarts[port].baud : 0; }
size_t api_uart_take_tx(int port, int64_t until, RtodTxByte* out, size_t cap) {
  if (port < 0 || port >= kNumUarts) return 0;
  Uart& u = g.uarts[port];
  size_t n = 0;
  for (; n < u.tx_log.size() && n < cap; n++) {
    const TxByte& b = u.tx_log[n];
    if (until >= 0 && b.t > (uint64_t)until) break;
    out[n] = RtodTxByte{(int64_t)b.t, b.b};
  }
  u.tx_log.erase(u.tx_log.begin(), u.tx_log.begin() + (long)n);
  return n;
}
void api_uart_inject(int port, const RtodTxByte* bytes, size_t n) {
  if (port < 0 || port >= kNumUarts) return;
  for (size_t i = 0; i < n; i++) {
    Event e;
    e.type = EV_UART;
    e.a = port;
    e.b = bytes[i].b;
    push_event(api_time(bytes[i].t, g.st.late_uart), std::move(e));
  }
}
void api_udp_inject(int64_t t, uint32_t ip, uint16_t sport, uint16_t dport, const uint8_t* data, size_t len) {
#if defined(RTOD_BOARD_HUZZAH32)
  Event e;
  e.type = EV_UDP;
  e.dg.ip = ip;
  e.dg.sport = sport;
  e.dg.dport = dport;
  e.dg.data.assign(data, data + len);
  e.dg.t = api_time(t, g.st.late_udp);
  uint64_t tt = e.dg.t;
  push_event(tt, std::move(e));
#else
  (void)t, (void)ip, (void)sport, (void)dport, (void)data, (void)len;
#endif
}
int api_udp_take_one(int64_t* t, uint16_t* sport, uint32_t* ip, uint16_t* dport, uint8_t* buf, size_t cap,
                     size_t* len) {
#if defined(RTOD_BOARD_HUZZAH32)
  auto& log = g.wifi.tx_log;
  if (log.empty()) return 0;
  const UdpDatagram& d = log.front();
  *t = (int64_t)d.t;
  *sport = d.sport;
  *ip = d.ip;
  *dport = d.dport;
  size_t n = std::min(cap, d.data.size());
  memcpy(buf, d.data.data(), n);
  *len = n;
  log.erase(log.begin());
  return 1;
#else
  (void)t, (void)sport, (void)ip, (void)dport, (void)buf, (void)cap, (void)len;
  return 0;
#endif
}
void api_wifi_set_link(int up) {
#if defined(RTOD_BOARD_HUZZAH32)
  wifi_set_link(up != 0, std::string(), -1);
  g.ff.epoch++;
#else
  (void)up;
#endif
}

const RtodBoardApi kApi = {RTOD_BOARD_API_VERSION, &rtod::run_until_api, api_now, api_idle_until, api_set_peek,
                           api_next_event, api_set_watch, api_drive_pin, api_pending_outputs,
                           api_take_pin_events, api_uart_baud, api_uart_take_tx, api_uart_inject, api_udp_inject,
                           api_udp_take_one, api_wifi_set_link};

}  // namespace

static const char* const kCostNames[C_COUNT] = {
#define RTOD_X(n, a, e) #n,
    RTOD_COSTS(RTOD_X)
#undef RTOD_X
};

static void check_pin(int pin) {
  if (pin < 0 || pin >= kNumPins) throw py::value_error("pin " + std::to_string(pin) + " out of range");
}

static void check_port(int port) {
  if (port < 0 || port >= kNumUarts) throw py::value_error("uart port " + std::to_string(port) + " out of range");
}

static uint64_t event_time(int64_t t, uint64_t& late_counter) {
  if (t < 0) throw py::value_error("negative time");
  uint64_t tt = (uint64_t)t;
  if (tt < g.now) {
    late_counter++;
    tt = g.now;
  }
  return tt;
}

static void no_wifi() {
#if !defined(RTOD_BOARD_HUZZAH32)
  throw std::runtime_error(std::string("board ") + kBoardName + " has no WiFi");
#endif
}

// Entry point. Not PYBIND11_MODULE: pybind11 3.x caches extension modules by
// their spec name ("__pybind11_module_cache" in the interpreter state), so a
// second copy of this .so loaded under the same name would get the first
// copy's module object (and thus the first board). This is the same
// multi-phase init without that cache.
static const RtodImageInfo* g_image = nullptr;
static void rtod_init_module(py::module_& m);
namespace rtod {
const char* image_name() { return g_image ? g_image->image : "?"; }
}  // namespace rtod

static int rtod_exec(PyObject* pm) {
  try {
    pybind11::detail::ensure_internals();
    auto m = py::reinterpret_borrow<py::module_>(pm);
    rtod_init_module(m);
    return 0;
  }
  PYBIND11_CATCH_INIT_EXCEPTIONS
  return -1;
}

PyObject* rtod_module_create(const RtodImageInfo* info) {
  PYBIND11_CHECK_PYTHON_VERSION
  try {
    pybind11::detail::ensure_internals();
    g_image = info;
    static PyModuleDef_Slot slots[] = {{Py_mod_exec, reinterpret_cast<void*>(&rtod_exec)}, {0, nullptr}};
    static PyModuleDef def{PyModuleDef_HEAD_INIT, info->module_name, nullptr, 0, nullptr, slots,
                           nullptr, nullptr, nullptr};
    return PyModuleDef_Init(&def);
  }
  PYBIND11_CATCH_INIT_EXCEPTIONS
  return nullptr;
}

void rtod_library_api(py::module_& m);   // library_api.cpp

static void rtod_init_module(py::module_& m) {
  rtod_library_api(m);
  const RtodImageInfo& im = *g_image;
  apply_image_costs(im.image);   // the timing model's per-image calibration (timing.cpp)
  m.doc() = std::string("One native board of the spiking-rtod rig (firmware image ") + im.image + ").";
  m.attr("IMAGE") = im.image;
  m.attr("FIRMWARE_ID") = im.firmware_id32;      // what the firmware reports (TLM_IDENT / BRIDGE_IDENT)
  m.attr("FIRMWARE_ID_HEX") = im.firmware_id;
  m.attr("MODULE_HASH") = im.module_hash;
  m.attr("MANIFEST") = im.manifest;              // JSON: what this module was built from
  m.attr("BOARD") = kBoardName;
  m.attr("NUM_PINS") = kNumPins;
  m.attr("NUM_UARTS") = kNumUarts;

  m.def("run_until", &rtod::run_until, py::arg("t_ns"), py::call_guard<py::gil_scoped_release>(),
        "Run the firmware until its clock reaches t_ns. 0 = reached, 1 = a watched pin changed.");
  m.def("now_ns", [] { return g.now; });
  m.def(
      "api", [] { return py::capsule((void*)&kApi, RTOD_BOARD_API_NAME); },
      "This board's C function table (emu/core/board_api.h) for the co-simulation kernel.");
  m.def("idle_until", [] { return ff_idle_until(); },
        "The instant before which the firmware does nothing observable, given no new input (the end of its "
        "verified idle window), or now_ns().");
  m.def(
      "set_peek", [](int64_t t) { g.ff.peek_until = t < 0 ? 0 : (uint64_t)t; }, py::arg("t_ns"),
      "How far beyond the run_until horizon the fast-forward may verify idle passes (0: the horizon).");

  m.def(
      "set_watch",
      [](int pin, bool on) {
        check_pin(pin);
        g.pins[pin].watch = on;
        g.ff.epoch++;
      },
      py::arg("pin"), py::arg("on") = true);

  m.def(
      "drive_analog",
      [](int pin, int value) {
        check_pin(pin);
        g.pins[pin].analog = (uint16_t)value;
        g.ff.epoch++;   // what analogRead returns changed: no idle pass spans this
      },
      py::arg("pin"), py::arg("value"), "Value analogRead(pin) returns from now on.");

  // one cheap call per step for the scheduler: which take_* would return something
  m.def("pending_outputs", &api_pending_outputs,
        "Bit 0: pin events; bit 1+port: UART TX bytes on that port; bit 8: UDP datagrams sent.");

  // step, drive_pin, drive_pulse, take_pin_events, set_result_types: the
  // Python driving loop's calls, without pybind11 (drive_calls.h)
  if (rtod_drive::add(m.ptr(), &kApi, kNumPins, kNumUarts) < 0) throw py::error_already_set();

  m.def(
      "uart_baud",
      [](int port) {
        check_port(port);
        return g.uarts[port].baud;
      },
      py::arg("port"), "The port's configured baud (0 before begin()).");

  m.def("take_observations", [] {
    py::list out;
    for (const Observation& o : g.observations) out.append(py::make_tuple(o.t, o.point, o.a, o.b, o.c));
    g.observations.clear();
    return out;
  }, "[(t_ns, point, a, b, c)] of the sketch's observation hook (firmware/romeo_ble/observe.h) since the last call.");

  m.def(
      "pin_state",
      [](int pin) {
        check_pin(pin);
        const Pin& p = g.pins[pin];
        int in = p.driven ? p.ext : (p.mode == RM_INPUT_PULLUP ? 1 : 0);
        return py::make_tuple((int)p.mode, (int)p.out, p.pwm_on ? (int)p.pwm : 0, in);
      },
      py::arg("pin"));

  m.def(
      "uart_inject",
      [](int port, const std::vector<std::pair<int64_t, int>>& bytes) {
        check_port(port);
        for (const auto& tb : bytes) {
          Event e;
          e.type = EV_UART;
          e.a = port;
          e.b = tb.second & 0xFF;
          push_event(event_time(tb.first, g.st.late_uart), std::move(e));
        }
      },
      py::arg("port"), py::arg("bytes"));

  m.def(
      "uart_take_tx",
      [](int port, int64_t until) {
        check_port(port);
        Uart& u = g.uarts[port];
        py::list out;
        size_t n = 0;
        for (; n < u.tx_log.size(); n++) {
          const TxByte& b = u.tx_log[n];
          if (until >= 0 && b.t > (uint64_t)until) break;
          out.append(py::make_tuple(b.t, (int)b.b));
        }
        u.tx_log.erase(u.tx_log.begin(), u.tx_log.begin() + (long)n);
        return out;
      },
      py::arg("port"), py::arg("until_ns") = -1,
      "Bytes sent: (t_ns end of stop bit, byte). Committed bytes may end after now_ns(); until_ns >= 0 "
      "returns only those ending by then.");

  m.def(
      "uart_info",
      [](int port) {
        check_port(port);
        Uart& u = g.uarts[port];
        size_t queued = 0;
        for (uint64_t s : u.tx_start)
          if (s > g.now) queued++;
        py::dict d;
        d["baud"] = u.baud;
        d["bits_per_byte"] = u.bits;
        d["byte_ns"] = u.baud ? u.byte_ns : 0;
        d["rx_buffer"] = u.rx_size;
        d["rx_capacity"] = u.rx_cap;
        d["tx_buffer"] = u.tx_size;
        d["tx_capacity"] = u.tx_cap;
        d["rx_pending"] = u.rx.size();
        d["tx_queued"] = queued;
        d["tx_busy_until_ns"] = u.line_free;
        d["rx_overflows"] = u.rx_overflows;
        d["rx_bytes"] = u.rx_bytes;
        d["rx_dropped_closed"] = u.rx_dropped_closed;
        d["tx_bytes"] = u.tx_bytes;
        d["tx_dropped"] = u.tx_dropped;
        d["tx_blocked"] = u.tx_blocked;
        d["tx_blocked_ns"] = u.tx_blocked_ns;
        return d;
      },
      py::arg("port"));

  m.def(
      "udp_inject",
      [](int64_t t, const std::string& src_ip, int src_port, int dst_port, py::bytes payload) {
        no_wifi();
        bool ok = false;
        uint32_t ip = parse_ip(src_ip.c_str(), &ok);
        if (!ok) throw py::value_error("bad src_ip '" + src_ip + "'");
        Event e;
        e.type = EV_UDP;
        e.dg.ip = ip;
        e.dg.sport = (uint16_t)src_port;
        e.dg.dport = (uint16_t)dst_port;
        std::string s = payload;
        e.dg.data.assign(s.begin(), s.end());
        e.dg.t = event_time(t, g.st.late_udp);
        uint64_t tt = e.dg.t;
        push_event(tt, std::move(e));
      },
      py::arg("t_ns"), py::arg("src_ip"), py::arg("src_port"), py::arg("dst_port"), py::arg("payload"));

  m.def("udp_take_tx", [] {
    no_wifi();
    py::list out;
    for (const UdpDatagram& d : g.wifi.tx_log)
      out.append(py::make_tuple(d.t, (int)d.sport, ip_to_string(d.ip), (int)d.dport,
                                py::bytes((const char*)d.data.data(), d.data.size())));
    g.wifi.tx_log.clear();
    return out;
  });

  m.def(
      "wifi_set_link",
      [](bool up, const std::string& ip, int status) {
        no_wifi();
#if defined(RTOD_BOARD_HUZZAH32)
        wifi_set_link(up, ip, status);
        g.ff.epoch++;
#else
        (void)up, (void)ip, (void)status;
#endif
      },
      py::arg("up"), py::arg("ip") = "", py::arg("status") = -1,
      "Radio link up/down at the board's current instant. ip: the station IP (default 192.168.1.50) "
      "used while connected in STA mode. status: wl_status_t reported while down (default "
      "WL_CONNECTION_LOST after a loss, else WL_DISCONNECTED).");

  m.def("wifi_info", [] {
    no_wifi();
    py::dict d;
#if defined(RTOD_BOARD_HUZZAH32)
    Wifi& w = g.wifi;
    static const char* modes[] = {"off", "sta", "ap", "ap_sta"};
    d["mode"] = modes[w.mode & 3];
    d["ssid"] = (w.mode & 2) ? w.ap_ssid : w.sta_ssid;
    d["ap_ssid"] = w.ap_ssid;
    d["sta_ssid"] = w.sta_ssid;
    d["ap_on"] = w.ap_on;
    d["ap_ip"] = ip_to_string(w.ap_ip);
    d["ip"] = ip_to_string(board_ip());
    d["status"] = wifi_status();
    d["link"] = w.link;
    d["connected"] = sta_connected();
    d["stations"] = (ap_up() && w.link) ? 1 : 0;
    d["auto_reconnect"] = w.auto_reconnect;
    d["begin_calls"] = w.begin_calls;
    d["softap_calls"] = w.softap_calls;
    d["reconnect_calls"] = w.reconnect_calls;
    d["disconnect_calls"] = w.disconnect_calls;
    d["udp_tx"] = w.udp_tx;
    d["udp_tx_dropped"] = w.udp_tx_dropped;
    d["udp_rx"] = w.udp_rx;
    d["udp_rx_no_socket"] = w.udp_rx_no_socket;
    d["udp_rx_link_down"] = w.udp_rx_link_down;
    d["udp_rx_overflows"] = w.udp_rx_overflows;
    d["udp_rx_queue"] = w.udp_rx_queue;
    py::list ports;
    for (UdpSock* s : w.socks)
      if (s->bound) ports.append(s->port);
    d["udp_ports"] = ports;
#endif
    return d;
  });

  m.def("stats", [] {
    py::dict d;
    const Stats& s = g.st;
    d["steps"] = s.steps;
    d["resumes"] = s.resumes;
    d["yields"] = s.yields;
    d["isr_calls"] = s.isr_calls;
    d["isr_deferred"] = s.isr_deferred;
    d["isr_merged"] = s.isr_merged;
    d["isr_ns"] = g.isr_ns_total;
    d["late_edges"] = s.late_edges;
    d["late_uart"] = s.late_uart;
    d["late_udp"] = s.late_udp;
    d["api_calls"] = s.api_calls;
    d["loops"] = s.loops;
    d["events"] = s.events;
    d["events_pending"] = g.events.size();
    d["watch_stops"] = s.watch_stops;
    d["bad_pin_calls"] = s.bad_pin_calls;
    d["interrupts_enabled"] = g.irq_enabled;
    d["in_isr"] = g.in_isr;
    d["crashed"] = g.crashed;
    d["fast_forward"] = g.ff.enabled;
    d["passes_run"] = s.loops;
    d["passes_skipped"] = g.ff.skipped;
    d["ff_verified"] = g.ff.verified;
    d["ff_attempts"] = g.ff.attempts;
    d["ff_probes"] = g.ff.probes;
    d["ff_probe_fails"] = g.ff.probe_fails;
    d["ff_memory_bytes"] = g.ff.snap.size();
    d["ff_window_hits"] = g.ff.window_hits;
    d["ff_snapshots"] = g.ff.snapshots;
    d["ff_snapshots_deferred"] = g.ff.snaps_deferred;
    // the ROMEO timing model's background ISRs (timing.cpp)
    d["timer0_isrs"] = g.bg.t0_isrs;
    d["uart_rx_isrs"] = g.bg.rx_isrs;
    d["uart_tx_isrs"] = g.bg.udre_isrs;
    d["bg_isr_ns"] = g.bg.ns_total;
    return d;
  });

  m.def(
      "set_costs",
      [](const std::map<std::string, int64_t>& costs) {
        for (const auto& kv : costs) {
          int id = -1;
          for (int i = 0; i < C_COUNT; i++)
            if (kv.first == kCostNames[i]) id = i;
          if (id < 0) throw py::key_error("unknown cost '" + kv.first + "'");
          if (kv.second < 0) throw py::value_error("negative cost for '" + kv.first + "'");
          g.costs[id] = (uint64_t)kv.second;
          g.ff.epoch++;
          // a loop() iteration must advance time, or a sketch polling only
          // free calls would spin forever at one instant
          if (id == C_loop && g.costs[id] == 0) g.costs[id] = 1;
        }
      },
      py::arg("costs"), "Virtual-time cost (ns) per Arduino call, by name; see get_costs().");

  m.def("get_costs", [] {
    py::dict d;
    for (int i = 0; i < C_COUNT; i++) d[kCostNames[i]] = g.costs[i];
    return d;
  });

  m.def(
      "set_config",
      [](const std::map<std::string, int64_t>& cfg) {
        for (const auto& kv : cfg) {
          if (kv.first == "udp_rx_queue") {
            g.wifi.udp_rx_queue = (size_t)(kv.second < 1 ? 1 : kv.second);
          } else if (kv.first == "fast_forward") {
            g.ff.enabled = kv.second != 0;
            g.ff.want_snap = g.ff.prev_clean = false;
          } else if (kv.first == "random_seed") {
            rtod::esp_random_seed((uint64_t)kv.second);
          } else {
            throw py::key_error("unknown config '" + kv.first + "'");
          }
        }
      },
      py::arg("config"),
      "Board settings: udp_rx_queue (datagrams queued per socket, default 6); fast_forward (1, default: "
      "skip idle loop() passes, verified; 0: run every pass); random_seed (the ESP32's esp_random, per boot).");
}
