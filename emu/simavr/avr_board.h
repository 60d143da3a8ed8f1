// avr_board.h - the Romeo BLE's real AVR build (the ELF that gets flashed)
// on libsimavr's ATmega328P, behind the same board interface as a native
// board module (emu/core/board_api.h).
//
// What the part does, and where simavr is not the silicon:
//   time      16 MHz: t_ns = cycle * 62.5 (floor); run_until(t) runs whole
//             instructions until the cycle reaches t (an instruction that
//             crosses t runs to its end, so the CPU may be up to a few cycles
//             ahead of now(); now() is t exactly, as for native boards);
//   pins      Arduino D0..D7 = PD0..7, D8..D13 = PB0..5, A0..A5 (14..19) =
//             PC0..5. Level events (kind 0) for output pins from the port
//             registers, mode events (kind 2) from DDR/PORT, PWM duty events
//             (kind 1) on the six PWM pins from the timers' compare-output
//             bits and OCR registers (COM connected: the OCR value; not
//             connected: 0 or 255 from the PORT bit). drive_pin() raises the
//             pin's IRQ at the edge's cycle, so the external-interrupt unit
//             turns D2/D3 edges into INT0/INT1 as on the chip;
//   UART0     simavr 1.6 counts 11 bits per 8N1 byte and sets UDRE only once
//             a byte has left the shift register (no transmit double
//             buffering). The part follows the ATmega328P datasheet instead
//             (section 19.6): a byte written to an idle transmitter moves to
//             the shift register at once and UDRE is set again; a byte
//             written while one is shifting waits in UDR and moves when the
//             stop bit ends; a frame is start + data + parity + stop bits at
//             the UBRR/U2X baud. Each byte is logged with the instant its stop
//             bit ends. RX: a byte enters the two-byte receive FIFO when its
//             stop bit ends (RXC raised then, re-raised while the FIFO holds
//             data); a third byte arriving while two wait is lost (data
//             overrun, counted as rx_overflows);
//   crashes   simavr's CPU crash states, every error it logs (an invalid
//             opcode, a write outside RAM, a PC outside flash), a jump to the
//             reset vector and SLEEP with interrupts off stop the part; run_until
//             then throws std::runtime_error naming the image and the cycle,
//             and keeps throwing.
// Fast-forward: none. idle_until() is now(): the kernel steps every quantum
// while this board is in the robot (exact, simply not skipped).
#pragma once

#include <stddef.h>
#include <stdint.h>

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "board_api.h"

struct avr_t;
struct avr_irq_t;
struct avr_uart_t;

namespace rtod {
namespace simavr {

constexpr int kNumPins = 20;
constexpr uint32_t kFrequency = 16000000;

// What simavr's logger writes into (found through avr->custom.data): the
// logger is one function for the whole process, whichever copy of this
// module installed it last, so the record has a fixed layout and a magic.
struct LogSink {
  static constexpr uint32_t kMagic = 0x52544f44;   // "RTOD"
  uint32_t magic = kMagic;
  int errors = 0;        // LOG_ERROR messages (each one stops the part)
  int warnings = 0;
  int isr_depth = 0;     // interrupts running (for the entry cycles, avr_board.cpp)
  int64_t isr_entries = 0;
  char first_error[240] = {0};
  char last_warning[240] = {0};
};

struct PinEvent {
  int64_t t;
  int pin, kind, value;
};

class AvrBoard {
 public:
  AvrBoard(const std::string& elf, const std::string& image);
  ~AvrBoard();
  AvrBoard(const AvrBoard&) = delete;
  AvrBoard& operator=(const AvrBoard&) = delete;

  // ---- the board interface (board_api.h semantics)
  int run_until(int64_t t);   // 0 reached, 1 stopped on a watched pin; throws when crashed
  int64_t now() const { return now_; }
  int64_t next_event() const;
  void set_watch(int pin, bool on);
  void drive_pin(int pin, int64_t t, int level);
  void drive_analog(int pin, int value);
  int pending_outputs() const;
  size_t take_pin_events(RtodPinEvent* out, size_t cap);
  uint32_t uart_baud() const;
  size_t uart_take_tx(int64_t until, RtodTxByte* out, size_t cap);
  void uart_inject(const RtodTxByte* bytes, size_t n);

  // ---- PC probes (calibration: when the CPU reaches given code addresses)
  void set_pc_probes(const std::vector<uint32_t>& byte_addrs);
  std::vector<std::pair<uint64_t, uint32_t>> take_pc_hits();   // (cycle, byte address)
  // ---- observation probes (decision margins, rtod_emu.decisions): at these
  // function entries, the argument registers r18..r25 and the 8 bytes of
  // SRAM that r24:r25 (the first argument, e.g. `this`) points at
  struct ObsHit {
    uint64_t cycle;
    uint32_t addr;
    uint8_t regs[8];   // r18..r25
    uint8_t mem[8];    // SRAM[r24:r25 ..+8] (0 outside the RAM)
  };
  void set_obs_probes(const std::vector<uint32_t>& byte_addrs);
  std::vector<ObsHit> take_obs_hits();

  // ---- observation
  struct PinState {
    int mode, out, pwm, in;
  };
  PinState pin_state(int pin) const;
  std::map<std::string, int64_t> uart_info() const;
  std::map<std::string, int64_t> stats() const;
  std::string crash_text() const { return crash_; }
  bool crashed() const { return !crash_.empty(); }
  uint64_t cycle() const;
  const std::string& image() const { return image_; }

  // ---- simavr callbacks (static trampolines in avr_board.cpp)
  void on_pin_irq(int pin, uint32_t value);
  void on_ddr(int port, uint32_t value);
  void on_port_reg(int port, uint32_t value);
  void on_pwm_reg();
  void on_udr_written(uint8_t value);
  void on_ucsrb_written();
  uint64_t on_tx_shift_end(uint64_t when);
  uint64_t on_rx_level(uint64_t when);

 private:
  struct Input {
    int kind;   // 0 pin edge, 1 UART byte
    int a, b;   // pin, level / byte
  };
  void apply(const Input& in);
  void fail(const std::string& why);
  void check_state();
  void log_event(int pin, int kind, int value);
  void output_levels(int port);
  void redrive();
  void tx_fixup();
  uint32_t byte_cycles() const;      // one UART frame at the configured baud and format
  uint32_t cycles_per_bit() const;
  void wake_at(uint64_t cycle);      // a cycle timer so a sleeping CPU stops there

  LogSink log_;                      // first: simavr's logger finds it through avr->custom.data
  std::string image_, elf_;
  avr_t* avr_ = nullptr;
  avr_uart_t* uart_ = nullptr;
  avr_irq_t* pin_irq_[kNumPins] = {};
  int64_t now_ = 0;
  std::string crash_;
  // inputs in time order: (t_ns, seq) -> input
  std::map<std::pair<int64_t, uint64_t>, Input> inputs_;
  uint64_t input_seq_ = 0;
  // pins as the part last reported them
  bool watch_[kNumPins] = {};
  bool watch_hit_ = false;
  uint64_t watch_cycle_ = 0;
  int out_level_[kNumPins] = {};
  int mode_[kNumPins] = {};
  int pwm_[kNumPins] = {};
  bool ext_driven_[kNumPins] = {};
  int ext_level_[kNumPins] = {};
  bool driving_ = false;             // the part itself is raising a pin IRQ
  bool redrive_ = false;             // a pull-up overrode an external driver: drive again
  uint8_t ddr_[3] = {}, port_[3] = {};   // B, C, D as last seen
  std::vector<PinEvent> pin_events_;
  // UART0 transmitter (datasheet model) and receiver
  uint64_t shift_end_ = 0;           // cycle at which the byte in the shift register has left
  bool udr_full_ = false;
  bool tx_fixup_ = false, udre_now_ = false;
  void* pump_fn_ = nullptr;          // simavr's TX pump, found on the first write, kept off
  std::vector<RtodTxByte> tx_log_;
  bool tx_timer_ = false;
  bool rx_timer_ = false;
  uint64_t wake_cycle_ = 0;
  std::vector<uint8_t> probe_;        // per flash word: 1 = record when the PC gets there
  std::vector<std::pair<uint64_t, uint32_t>> pc_hits_;
  std::vector<uint8_t> obs_probe_;    // per flash word: 1 = record an ObsHit there
  std::vector<ObsHit> obs_hits_;
  void obs_hit();
  // counters
  uint64_t steps_ = 0, watch_stops_ = 0, late_edges_ = 0, late_uart_ = 0;
  uint64_t tx_bytes_ = 0, tx_overruns_ = 0;
  uint64_t rx_bytes_ = 0, rx_overflows_ = 0, rx_dropped_closed_ = 0;
  uint64_t inputs_applied_ = 0;
};

}  // namespace simavr
}  // namespace rtod
