// board_api.h - the C table a native board module hands to the kernel.
//
// Each board module (one private copy of the .so per board) exports its
// functions both to Python (module.cpp, pybind11) and, for the co-simulation
// kernel (emu/kernel), as this table of plain C function pointers behind a
// PyCapsule named RTOD_BOARD_API_NAME (`module.api()`), so the kernel drives
// a board without going through Python. Plain C types only: the table is the
// contract between two shared objects.
#pragma once

#include <stddef.h>
#include <stdint.h>

#define RTOD_BOARD_API_NAME "rtod.board_api"
#define RTOD_BOARD_API_VERSION 1

extern "C" {

struct RtodPinEvent {
  int64_t t;
  int32_t pin, kind, value;   // kind: 0 level, 1 PWM duty, 2 pin mode (rig codes)
};

struct RtodTxByte {
  int64_t t;   // end of the stop bit
  uint8_t b;
};

struct RtodBoardApi {
  int version;   // RTOD_BOARD_API_VERSION
  // run the firmware until its clock reaches t: 0 reached, 1 stopped on a
  // watched pin; throws (C++) if the firmware crashed
  int (*run_until)(int64_t t);
  int64_t (*now)(void);
  // the instant before which the firmware does nothing observable, given no
  // new input (fast-forward window), or now()
  int64_t (*idle_until)(void);
  // how far beyond a horizon the fast-forward may verify idle passes
  void (*set_peek)(int64_t t);
  int64_t (*next_event)(void);   // instant of the next queued input, or INT64_MAX
  void (*set_watch)(int pin, int on);
  void (*drive_pin)(int pin, int64_t t, int level);
  // bit 0 pin events, bit 1+port UART TX on that port, bit 8 UDP datagrams
  int (*pending_outputs)(void);
  // copy up to cap pin events into out and drop them; returns how many
  size_t (*take_pin_events)(RtodPinEvent* out, size_t cap);
  uint32_t (*uart_baud)(int port);
  // committed TX bytes of a port (until < 0: all); copies up to cap, drops them
  size_t (*uart_take_tx)(int port, int64_t until, RtodTxByte* out, size_t cap);
  void (*uart_inject)(int port, const RtodTxByte* bytes, size_t n);
  // HUZZAH32 only (no-ops / 0 on the ROMEO)
  void (*udp_inject)(int64_t t, uint32_t src_ip, uint16_t src_port, uint16_t dst_port, const uint8_t* data,
                     size_t len);
  // the next datagram the firmware sent: returns 1 and fills the fields
  // (data copied into buf, *len set; cut to cap), 0 when none is left
  int (*udp_take_one)(int64_t* t, uint16_t* src_port, uint32_t* dst_ip, uint16_t* dst_port, uint8_t* buf,
                      size_t cap, size_t* len);
  void (*wifi_set_link)(int up);
};

}  // extern "C"
