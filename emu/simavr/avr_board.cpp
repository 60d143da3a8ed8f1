// avr_board.cpp - the Romeo BLE's AVR ELF on libsimavr (avr_board.h).
#include "avr_board.h"

#include <simavr/avr_adc.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_interrupts.h>
#include <simavr/sim_io.h>
#include <simavr/sim_irq.h>

#include <stdarg.h>

#include <algorithm>
#include <climits>
#include <cstdio>
#include <cstring>
#include <stdexcept>

// the accessors of simavr's UART input FIFO (avr_uart.h declares its type)
DEFINE_FIFO(uint16_t, uart_fifo);

namespace rtod {
namespace simavr {

// ATmega328P data-space addresses (datasheet, "Register Summary")
enum : uint16_t {
  A_TCCR0A = 0x44, A_OCR0A = 0x47, A_OCR0B = 0x48,
  A_TCCR1A = 0x80, A_OCR1AL = 0x88, A_OCR1AH = 0x89, A_OCR1BL = 0x8A, A_OCR1BH = 0x8B,
  A_TCCR2A = 0xB0, A_OCR2A = 0xB3, A_OCR2B = 0xB4,
  A_UCSR0A = 0xC0, A_UCSR0B = 0xC1, A_UCSR0C = 0xC2, A_UBRR0L = 0xC4, A_UBRR0H = 0xC5, A_UDR0 = 0xC6,
};
// UCSR0A/B/C bits
enum { U2X0 = 1, UCSZ02 = 2, TXEN0 = 3, RXEN0 = 4, UCSZ00 = 1, USBS0 = 3, UPM00 = 4 };

// the rig's pin-mode codes (emu/core/rtod_core.h RigMode)
enum { RM_INPUT = 0, RM_OUTPUT = 1, RM_INPUT_PULLUP = 2 };

// Arduino pin -> (port index 0 B, 1 C, 2 D; bit)
static void pin_port(int pin, int* port, int* bit) {
  if (pin < 8) *port = 2, *bit = pin;
  else if (pin < 14) *port = 0, *bit = pin - 8;
  else *port = 1, *bit = pin - 14;
}
static int port_pin(int port, int bit) {
  if (port == 2) return bit;
  if (port == 0) return bit < 6 ? 8 + bit : -1;
  return bit < 6 ? 14 + bit : -1;
}
static const char kPortName[3] = {'B', 'C', 'D'};
static const uint16_t kPinReg[3] = {0x23, 0x26, 0x29};   // PINB, PINC, PIND

// The six PWM pins of the Uno/Romeo wiring: compare output (TCCRnA bits) and its OCR
struct PwmPin {
  int pin;
  uint16_t tccr;
  int com_shift;       // COMnx1:0 at these bits of TCCRnA
  uint16_t ocr_lo, ocr_hi;   // ocr_hi 0: an 8-bit OCR
};
static const PwmPin kPwm[] = {
    {3, A_TCCR2A, 4, A_OCR2B, 0},   {5, A_TCCR0A, 4, A_OCR0B, 0},         {6, A_TCCR0A, 6, A_OCR0A, 0},
    {9, A_TCCR1A, 6, A_OCR1AL, A_OCR1AH}, {10, A_TCCR1A, 4, A_OCR1BL, A_OCR1BH}, {11, A_TCCR2A, 6, A_OCR2A, 0},
};

static inline int64_t t_of(uint64_t cycle) { return (int64_t)(cycle * 125 / 2); }            // 62.5 ns a cycle
static inline uint64_t cycle_of(int64_t t) { return t <= 0 ? 0 : ((uint64_t)t * 2 + 124) / 125; }   // ceil

// ------------------------------------------------------------------ hooks
namespace {

struct Hook {
  AvrBoard* b;
  int n;
};
Hook g_pin_hooks[kNumPins];
Hook g_port_hooks[3];

void pin_irq_cb(avr_irq_t*, uint32_t value, void* p) {
  Hook* h = static_cast<Hook*>(p);
  h->b->on_pin_irq(h->n, value);
}
void ddr_cb(avr_irq_t*, uint32_t value, void* p) {
  Hook* h = static_cast<Hook*>(p);
  h->b->on_ddr(h->n, value);
}
void port_cb(avr_irq_t*, uint32_t value, void* p) {
  Hook* h = static_cast<Hook*>(p);
  h->b->on_port_reg(h->n, value);
}
// register writes, seen through simavr's IO-memory IRQs (raised after the
// register's own handler has run)
void pwm_write_cb(avr_irq_t*, uint32_t, void* p) { static_cast<AvrBoard*>(p)->on_pwm_reg(); }
void udr_write_cb(avr_irq_t*, uint32_t v, void* p) { static_cast<AvrBoard*>(p)->on_udr_written((uint8_t)v); }
// (UCSR0B's IO-memory IRQ also fires on reads: on_ucsrb_written is idempotent)
void ucsrb_write_cb(avr_irq_t*, uint32_t, void* p) { static_cast<AvrBoard*>(p)->on_ucsrb_written(); }
avr_cycle_count_t tx_shift_cb(avr_t*, avr_cycle_count_t when, void* p) {
  return static_cast<AvrBoard*>(p)->on_tx_shift_end(when);
}
avr_cycle_count_t rx_level_cb(avr_t*, avr_cycle_count_t when, void* p) {
  return static_cast<AvrBoard*>(p)->on_rx_level(when);
}
// simavr 1.6 charges no cycles for taking an interrupt; the datasheet
// (ATmega328P 6.7.1, "Interrupt Response Time") says four: the PC pushed and
// the I flag cleared, before the vector's jump. Added here on entry (the
// table's RUNNING IRQ: the vector number when one starts, before simavr
// counts it as running; the outer one, or 0, at RETI).
void isr_entry_cb(avr_irq_t*, uint32_t value, void* p) {
  avr_t* a = static_cast<avr_t*>(p);
  (void)value;
  LogSink* s = static_cast<LogSink*>(a->custom.data);
  if (!s || s->magic != LogSink::kMagic) return;
  if ((int)a->interrupts.running_ptr >= s->isr_depth) {   // entry (RETI has already popped the running one)
    a->cycle += 4;
    s->isr_entries++;
    s->isr_depth = a->interrupts.running_ptr + 1;
  } else {
    s->isr_depth = a->interrupts.running_ptr;
  }
}
avr_cycle_count_t wake_cb(avr_t*, avr_cycle_count_t, void*) { return 0; }   // only ends a SLEEP early
void no_sleep(avr_t*, avr_cycle_count_t) {}   // simavr's default usleep()s to pace the wall clock

// One logger for the process (simavr's is global): the record it writes
// into hangs off avr->custom.data; anything else (messages without an avr,
// while an ELF loads) is kept here for the loader's error.
char g_load_error[240];

void logger(avr_t* avr, const int level, const char* fmt, va_list ap) {
  char buf[240];
  vsnprintf(buf, sizeof buf, fmt, ap);
  for (char* c = buf; *c; c++)   // one line, no colour codes
    if (*c == '\n' || *c == '\r' || *c == '\x1b') *c = ' ';
  LogSink* s = avr ? static_cast<LogSink*>(avr->custom.data) : nullptr;
  if (!s || s->magic != LogSink::kMagic) {
    if (level <= LOG_ERROR) snprintf(g_load_error, sizeof g_load_error, "%s", buf);
    return;
  }
  if (level <= LOG_ERROR) {
    if (s->errors++ == 0) snprintf(s->first_error, sizeof s->first_error, "%s", buf);
  } else if (level == LOG_WARNING) {
    s->warnings++;
    snprintf(s->last_warning, sizeof s->last_warning, "%s", buf);
  }
}

std::string trim(const char* s) {
  std::string out(s);
  while (!out.empty() && out.back() == ' ') out.pop_back();
  size_t i = 0;
  while (i < out.size() && out[i] == ' ') i++;
  // "[32m"-style leftovers of the colour codes after the ESC was blanked
  std::string clean;
  for (size_t k = i; k < out.size(); k++) {
    if (out[k] == '[' && k + 1 < out.size()) {
      size_t j = k + 1;
      while (j < out.size() && (isdigit((unsigned char)out[j]) || out[j] == ';')) j++;
      if (j < out.size() && out[j] == 'm') {
        k = j;
        continue;
      }
    }
    clean.push_back(out[k]);
  }
  return clean;
}

}  // namespace

// ------------------------------------------------------------------ setup
AvrBoard::AvrBoard(const std::string& elf, const std::string& image) : image_(image), elf_(elf) {
  avr_global_logger_set(logger);
  g_load_error[0] = 0;
  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf.c_str(), &fw) != 0)
    throw std::runtime_error("simavr cannot read the ELF " + elf + (g_load_error[0] ? ": " + trim(g_load_error) : ""));
  avr_ = avr_make_mcu_by_name("atmega328p");
  if (!avr_) throw std::runtime_error("this libsimavr has no atmega328p core");
  if (avr_init(avr_) != 0) throw std::runtime_error("simavr: avr_init failed");
  avr_->custom.data = &log_;
  avr_load_firmware(avr_, &fw);
  avr_->frequency = kFrequency;   // avr.mk's ELF has no .mmcu section
  avr_->vcc = avr_->avcc = avr_->aref = 5000;
  avr_->log = LOG_WARNING;
  avr_->sleep = no_sleep;
  if (log_.errors) throw std::runtime_error("simavr could not load " + elf + ": " + trim(log_.first_error));

  // UART0: no console echo, no usleep() when the firmware polls its flags
  uint32_t flags = 0;
  avr_ioctl(avr_, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(avr_, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  for (avr_io_t* io = avr_->io_port; io; io = io->next)
    if (io->kind && strcmp(io->kind, "uart") == 0 && reinterpret_cast<avr_uart_t*>(io)->name == '0')
      uart_ = reinterpret_cast<avr_uart_t*>(io);
  if (!uart_) throw std::runtime_error("simavr's atmega328p has no UART0");
  // the datasheet's reset values (19.10): transmitter and receiver off,
  // UBRR0 = 0. simavr 1.6 leaves UCSR0B with TXEN0/RXEN0 set, so before the
  // firmware's Serial.begin() the part read as a 1 MBd UART: a sender at
  // 38400 then reached it through the link's baud-mismatch model as ~18
  // garbage characters a byte (an RX interrupt storm of ~1.4 ms at boot).
  avr_->data[A_UCSR0B] = 0;
  avr_->data[A_UBRR0L] = 0;
  avr_->data[A_UBRR0H] = 0;

  for (int pin = 0; pin < kNumPins; pin++) {
    int port, bit;
    pin_port(pin, &port, &bit);
    pin_irq_[pin] = avr_io_getirq(avr_, AVR_IOCTL_IOPORT_GETIRQ(kPortName[port]), bit);
    if (!pin_irq_[pin]) throw std::runtime_error("simavr: no IRQ for Arduino pin " + std::to_string(pin));
    g_pin_hooks[pin] = Hook{this, pin};
    avr_irq_register_notify(pin_irq_[pin], pin_irq_cb, &g_pin_hooks[pin]);
  }
  for (int port = 0; port < 3; port++) {
    g_port_hooks[port] = Hook{this, port};
    avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_IOPORT_GETIRQ(kPortName[port]), IOPORT_IRQ_DIRECTION_ALL),
                            ddr_cb, &g_port_hooks[port]);
    avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_IOPORT_GETIRQ(kPortName[port]), IOPORT_IRQ_REG_PORT),
                            port_cb, &g_port_hooks[port]);
  }
  auto on_write = [this](uint16_t addr, void (*cb)(avr_irq_t*, uint32_t, void*)) {
    avr_irq_register_notify(avr_iomem_getirq(avr_, addr, nullptr, AVR_IOMEM_IRQ_ALL), cb, this);
  };
  for (uint16_t a : {A_TCCR0A, A_OCR0A, A_OCR0B, A_TCCR1A, A_OCR1AL, A_OCR1AH, A_OCR1BL, A_OCR1BH, A_TCCR2A,
                     A_OCR2A, A_OCR2B})
    on_write(a, pwm_write_cb);
  // a byte written to UDR0 (simavr raises UART_IRQ_OUTPUT only for writes with TXEN0 set)
  avr_irq_register_notify(avr_io_getirq(avr_, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), udr_write_cb, this);
  avr_irq_register_notify(avr_->interrupts.irq + AVR_INT_IRQ_RUNNING, isr_entry_cb, avr_);
  on_write(A_UCSR0B, ucsrb_write_cb);
}

AvrBoard::~AvrBoard() {
  if (avr_) {
    avr_->custom.data = nullptr;
    avr_terminate(avr_);
    free(avr_);
  }
}

uint64_t AvrBoard::cycle() const { return avr_->cycle; }

void AvrBoard::fail(const std::string& why) {
  if (!crash_.empty()) return;
  char head[160];
  snprintf(head, sizeof head, "firmware image %s crashed on simavr at cycle %llu (t=%.6f s, PC 0x%04x): ",
           image_.c_str(), (unsigned long long)avr_->cycle, (double)t_of(avr_->cycle) / 1e9, (unsigned)avr_->pc);
  crash_ = head + why + " [" + elf_ + "]";
}

void AvrBoard::check_state() {
  if (log_.errors) fail("simavr: " + trim(log_.first_error));
  else if (avr_->state == cpu_Crashed) fail("simavr stopped the CPU (crashed)");
  else if (avr_->state == cpu_Done) fail("SLEEP with interrupts disabled: the CPU can never wake");
  else if (avr_->state == cpu_Stopped) fail("simavr stopped the CPU");
  else if (avr_->pc == 0 && avr_->cycle > 0) fail("jump to the reset vector (a null function pointer or a reset)");
}

// ------------------------------------------------------------------ running
void AvrBoard::wake_at(uint64_t c) {
  if (c == wake_cycle_) return;
  avr_cycle_timer_cancel(avr_, wake_cb, this);
  if (c > avr_->cycle) avr_cycle_timer_register(avr_, c - avr_->cycle, wake_cb, this);
  wake_cycle_ = c;
}

int AvrBoard::run_until(int64_t t) {
  if (!crash_.empty()) throw std::runtime_error(crash_);
  steps_++;
  if (t <= now_) return 0;
  const uint64_t target = cycle_of(t);
  watch_hit_ = false;
  for (;;) {
    while (!inputs_.empty() && cycle_of(inputs_.begin()->first.first) <= avr_->cycle) {
      Input in = inputs_.begin()->second;
      inputs_.erase(inputs_.begin());
      apply(in);
    }
    if (avr_->cycle >= target) break;
    uint64_t stop = target;
    if (!inputs_.empty()) stop = std::min(stop, cycle_of(inputs_.begin()->first.first));
    wake_at(stop);
    while (avr_->cycle < stop) {
      avr_->run(avr_);
      if (!probe_.empty() && probe_[(avr_->pc >> 1) & 0x3FFF]) pc_hits_.push_back({avr_->cycle, avr_->pc});
      if (!obs_probe_.empty() && obs_probe_[(avr_->pc >> 1) & 0x3FFF]) obs_hit();
      if (tx_fixup_) tx_fixup();
      if (redrive_) redrive();
      if (log_.errors || avr_->state != cpu_Running || avr_->pc == 0) {
        if (avr_->state != cpu_Sleeping || log_.errors) {
          check_state();
          if (!crash_.empty()) throw std::runtime_error(crash_);
        }
      }
      if (watch_hit_) {
        watch_stops_++;
        now_ = std::max(now_, t_of(watch_cycle_));
        return 1;
      }
    }
  }
  now_ = t;
  return 0;
}

void AvrBoard::redrive() {
  redrive_ = false;
  driving_ = true;
  for (int pin = 0; pin < kNumPins; pin++) {
    int port, bit;
    pin_port(pin, &port, &bit);
    if (ext_driven_[pin] && ((avr_->data[kPinReg[port]] >> bit) & 1) != ext_level_[pin])
      avr_raise_irq(pin_irq_[pin], (uint32_t)ext_level_[pin]);
  }
  driving_ = false;
}

void AvrBoard::set_pc_probes(const std::vector<uint32_t>& addrs) {
  probe_.assign(addrs.empty() ? 0 : 0x4000, 0);   // 32 KiB of flash = 16 Ki words
  for (uint32_t a : addrs)
    if ((a >> 1) < 0x4000) probe_[a >> 1] = 1;
}

std::vector<std::pair<uint64_t, uint32_t>> AvrBoard::take_pc_hits() {
  std::vector<std::pair<uint64_t, uint32_t>> out;
  out.swap(pc_hits_);
  return out;
}

void AvrBoard::set_obs_probes(const std::vector<uint32_t>& addrs) {
  obs_probe_.assign(addrs.empty() ? 0 : 0x4000, 0);
  for (uint32_t a : addrs)
    if ((a >> 1) < 0x4000) obs_probe_[a >> 1] = 1;
}

void AvrBoard::obs_hit() {
  ObsHit h{avr_->cycle, avr_->pc, {}, {}};
  for (int i = 0; i < 8; i++) h.regs[i] = avr_->data[18 + i];
  uint32_t ptr = (uint32_t)avr_->data[24] | ((uint32_t)avr_->data[25] << 8);
  for (uint32_t i = 0; i < 8; i++)
    if (ptr + i >= 0x100 && ptr + i <= avr_->ramend) h.mem[i] = avr_->data[ptr + i];
  obs_hits_.push_back(h);
}

std::vector<AvrBoard::ObsHit> AvrBoard::take_obs_hits() {
  std::vector<ObsHit> out;
  out.swap(obs_hits_);
  return out;
}

int64_t AvrBoard::next_event() const { return inputs_.empty() ? INT64_MAX : inputs_.begin()->first.first; }

void AvrBoard::apply(const Input& in) {
  inputs_applied_++;
  if (in.kind == 0) {
    ext_driven_[in.a] = true;
    ext_level_[in.a] = in.b;
    driving_ = true;
    avr_raise_irq(pin_irq_[in.a], (uint32_t)in.b);
    driving_ = false;
    return;
  }
  // a UART byte whose stop bit ends now
  avr_t* a = avr_;
  avr_uart_t* u = uart_;
  if (!(a->data[A_UCSR0B] & (1 << RXEN0))) {
    rx_dropped_closed_++;
    return;
  }
  int waiting = (int)uart_fifo_get_read_size(&u->input);
  if (waiting >= 2) {   // UDR0's two-level FIFO is full: data overrun, the byte is lost
    rx_overflows_++;
    avr_regbit_setto(a, u->dor, 1);
    return;
  }
  uart_fifo_write(&u->input, (uint16_t)in.b);
  rx_bytes_++;
  if (!avr_regbit_get(a, u->rxc.raised)) {
    u->rxc_raise_time = a->cycle;
    u->rx_cnt = 0;
  }
  avr_raise_interrupt(a, &u->rxc);
  if (waiting >= 1 && !rx_timer_) {   // RXC is a level: keep it up while the FIFO holds data
    rx_timer_ = true;
    avr_cycle_timer_register(a, 16, rx_level_cb, this);
  }
}

uint64_t AvrBoard::on_rx_level(uint64_t when) {
  avr_t* a = avr_;
  avr_uart_t* u = uart_;
  if (uart_fifo_isempty(&u->input) || !(a->data[A_UCSR0B] & (1 << RXEN0))) {
    rx_timer_ = false;
    return 0;
  }
  if (!u->rxc.pending) avr_raise_interrupt(a, &u->rxc);
  return when + 16;
}

// ------------------------------------------------------------------ inputs
void AvrBoard::drive_pin(int pin, int64_t t, int level) {
  if (pin < 0 || pin >= kNumPins) return;
  if (t < now_) {
    late_edges_++;
    t = now_;
  }
  inputs_.emplace(std::make_pair(t, input_seq_++), Input{0, pin, level ? 1 : 0});
}

void AvrBoard::uart_inject(const RtodTxByte* bytes, size_t n) {
  for (size_t i = 0; i < n; i++) {
    int64_t t = bytes[i].t;
    if (t < now_) {
      late_uart_++;
      t = now_;
    }
    inputs_.emplace(std::make_pair(t, input_seq_++), Input{1, 0, bytes[i].b});
  }
}

void AvrBoard::drive_analog(int pin, int value) {
  int ch = pin >= 14 ? pin - 14 : pin;   // A0..A5 or channel 0..5
  if (ch < 0 || ch > 5) throw std::invalid_argument("analog pin " + std::to_string(pin) + " out of range");
  avr_irq_t* irq = avr_io_getirq(avr_, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + ch);
  if (!irq) throw std::runtime_error("simavr: no ADC input " + std::to_string(ch));
  uint32_t mv = (uint32_t)((int64_t)std::clamp(value, 0, 1023) * 5000 / 1023);   // 10-bit reading at AVcc = 5 V
  avr_raise_irq(irq, mv);
}

void AvrBoard::set_watch(int pin, bool on) {
  if (pin >= 0 && pin < kNumPins) watch_[pin] = on;
}

// ------------------------------------------------------------------ pins
void AvrBoard::log_event(int pin, int kind, int value) {
  pin_events_.push_back(PinEvent{t_of(avr_->cycle), pin, kind, value});
}

// A pin's IRQ: raised by the port for every output pin on each PORT write,
// by a timer's compare output (the PWM waveform), by the pull-up, and by
// drive_pin(). Output levels come from the PORT register instead (below),
// so only one case matters here: a pull-up raised on a pin an external
// driver holds must not win over the driver.
void AvrBoard::on_pin_irq(int pin, uint32_t value) {
  if (driving_ || !ext_driven_[pin]) return;
  int port, bit;
  pin_port(pin, &port, &bit);
  if (ddr_[port] & (1 << bit)) return;
  if ((int)((value & 0xFF) ? 1 : 0) != ext_level_[pin]) redrive_ = true;
}

// The output latch of the port's output pins: level events (the PWM
// waveform of a connected compare output is not one: see on_pwm_reg).
void AvrBoard::output_levels(int port) {
  for (int bit = 0; bit < 8; bit++) {
    int pin = port_pin(port, bit);
    if (pin < 0 || !(ddr_[port] & (1 << bit))) continue;
    int level = (port_[port] >> bit) & 1;
    if (level == out_level_[pin]) continue;
    out_level_[pin] = level;
    log_event(pin, 0, level);
    if (watch_[pin] && !watch_hit_) {
      watch_hit_ = true;
      watch_cycle_ = avr_->cycle;
    }
  }
}

void AvrBoard::on_ddr(int port, uint32_t value) {
  ddr_[port] = (uint8_t)value;
  for (int bit = 0; bit < 8; bit++) {
    int pin = port_pin(port, bit);
    if (pin < 0) continue;
    int m = (value & (1 << bit)) ? RM_OUTPUT : ((port_[port] & (1 << bit)) ? RM_INPUT_PULLUP : RM_INPUT);
    if (m != mode_[pin]) {
      mode_[pin] = m;
      log_event(pin, 2, m);
    }
  }
  output_levels(port);
}

void AvrBoard::on_port_reg(int port, uint32_t value) {
  port_[port] = (uint8_t)value;
  for (int bit = 0; bit < 8; bit++) {
    int pin = port_pin(port, bit);
    if (pin < 0 || (ddr_[port] & (1 << bit))) continue;
    int m = (value & (1 << bit)) ? RM_INPUT_PULLUP : RM_INPUT;
    if (m != mode_[pin]) {
      mode_[pin] = m;
      log_event(pin, 2, m);
    }
  }
  output_levels(port);
  on_pwm_reg();
}

void AvrBoard::on_pwm_reg() {
  const uint8_t* d = avr_->data;
  for (const PwmPin& p : kPwm) {
    int com = (d[p.tccr] >> p.com_shift) & 3;
    int port, bit;
    pin_port(p.pin, &port, &bit);
    int duty;
    if (com >= 2) {
      int ocr = d[p.ocr_lo] | (p.ocr_hi ? d[p.ocr_hi] << 8 : 0);
      if (ocr > 255) ocr = 255;
      duty = com == 2 ? ocr : 255 - ocr;   // non-inverting / inverting compare output
    } else {
      duty = (port_[port] & (1 << bit)) ? 255 : 0;   // compare output off: the PORT bit drives the pin
    }
    if (duty != pwm_[p.pin]) {
      pwm_[p.pin] = duty;
      log_event(p.pin, 1, duty);
    }
  }
}

int AvrBoard::pending_outputs() const { return (pin_events_.empty() ? 0 : 1) | (tx_log_.empty() ? 0 : 2); }

size_t AvrBoard::take_pin_events(RtodPinEvent* out, size_t cap) {
  size_t n = std::min(cap, pin_events_.size());
  for (size_t i = 0; i < n; i++) {
    const PinEvent& e = pin_events_[i];
    out[i] = RtodPinEvent{e.t, e.pin, e.kind, e.value};
  }
  pin_events_.erase(pin_events_.begin(), pin_events_.begin() + (long)n);
  return n;
}

AvrBoard::PinState AvrBoard::pin_state(int pin) const {
  if (pin < 0 || pin >= kNumPins) throw std::invalid_argument("pin " + std::to_string(pin) + " out of range");
  int port, bit;
  pin_port(pin, &port, &bit);
  int in = (avr_->data[kPinReg[port]] >> bit) & 1;
  bool pwm_pin = false;
  for (const PwmPin& p : kPwm) pwm_pin |= p.pin == pin;
  int pwm = 0;
  if (pwm_pin) {
    for (const PwmPin& p : kPwm)
      if (p.pin == pin && ((avr_->data[p.tccr] >> p.com_shift) & 3) >= 2) pwm = pwm_[pin];
  }
  return PinState{mode_[pin], (port_[port] >> bit) & 1, pwm, in};
}

// ------------------------------------------------------------------ UART0
uint32_t AvrBoard::cycles_per_bit() const {
  const uint8_t* d = avr_->data;
  uint32_t ubrr = d[A_UBRR0L] | ((d[A_UBRR0H] & 0x0F) << 8);
  return (ubrr + 1) * ((d[A_UCSR0A] & (1 << U2X0)) ? 8 : 16);
}

uint32_t AvrBoard::byte_cycles() const {
  const uint8_t* d = avr_->data;
  static const int kData[8] = {5, 6, 7, 8, 8, 8, 8, 9};
  int size = ((d[A_UCSR0C] >> UCSZ00) & 3) | ((d[A_UCSR0B] & (1 << UCSZ02)) ? 4 : 0);
  int bits = 1 + kData[size] + (((d[A_UCSR0C] >> UPM00) & 3) ? 1 : 0) + ((d[A_UCSR0C] & (1 << USBS0)) ? 2 : 1);
  return cycles_per_bit() * (uint32_t)bits;
}

uint32_t AvrBoard::uart_baud() const {
  if (!(avr_->data[A_UCSR0B] & ((1 << TXEN0) | (1 << RXEN0)))) return 0;
  uint32_t cpb = cycles_per_bit();
  return (kFrequency + cpb / 2) / cpb;
}

// A byte written to UDR0 (inside simavr's UDR0 handler, which then counts
// it and starts its TX pump: both undone after the instruction, tx_fixup()).
// The datasheet's transmitter instead.
void AvrBoard::on_udr_written(uint8_t v) {
  avr_t* a = avr_;
  avr_uart_t* u = uart_;
  tx_fixup_ = true;
  const uint64_t now = a->cycle, len = byte_cycles();
  if (udr_full_) {   // written while UDRE was clear: the datasheet leaves it undefined; the byte is lost
    tx_overruns_++;
    return;
  }
  uint64_t start;
  if (shift_end_ <= now) {   // idle transmitter: into the shift register at once, UDR empty again
    start = now;
    shift_end_ = now + len;
    udre_now_ = true;        // set once simavr's handler (which clears UDRE) has returned
  } else {                   // waits in UDR until the stop bit of the byte being shifted
    start = shift_end_;
    shift_end_ += len;
    udr_full_ = true;
  }
  (void)u;
  tx_log_.push_back(RtodTxByte{t_of(start + len), v});
  tx_bytes_++;
  if (!tx_timer_) {
    tx_timer_ = true;
    avr_cycle_timer_register(a, (udr_full_ ? start : shift_end_) - now, tx_shift_cb, this);
  }
}

void AvrBoard::tx_fixup() {
  tx_fixup_ = false;
  avr_t* a = avr_;
  avr_uart_t* u = uart_;
  if (!pump_fn_)
    for (avr_cycle_timer_slot_t* s = a->cycle_timers.timer; s; s = s->next)
      if (s->param == u) pump_fn_ = (void*)s->timer;
  if (pump_fn_) avr_cycle_timer_cancel(a, (avr_cycle_timer_t)pump_fn_, u);
  u->tx_cnt = 0;
  if (udre_now_) {
    udre_now_ = false;
    avr_raise_interrupt(a, &u->udrc);
  }
}

// The shift register finished a byte (or took the one waiting in UDR).
uint64_t AvrBoard::on_tx_shift_end(uint64_t when) {
  avr_t* a = avr_;
  avr_uart_t* u = uart_;
  if (udr_full_) {   // UDR -> shift register: UDRE set, next stop: the end of that byte
    udr_full_ = false;
    avr_raise_interrupt(a, &u->udrc);
    return shift_end_ > when ? shift_end_ : when + 1;
  }
  if (shift_end_ > when) return shift_end_;   // a byte written meanwhile to the idle register
  avr_raise_interrupt(a, &u->txc);            // transmitter empty: TXC
  tx_timer_ = false;
  return 0;
}

// After simavr's UCSR0B handler, which raises UDRE whenever UDRIE is
// switched on while its own pump is idle (always, here): not while UDR holds
// a byte.
void AvrBoard::on_ucsrb_written() {
  if (udr_full_) avr_clear_interrupt(avr_, &uart_->udrc);
}

size_t AvrBoard::uart_take_tx(int64_t until, RtodTxByte* out, size_t cap) {
  size_t n = 0;
  for (; n < tx_log_.size() && n < cap; n++) {
    if (until >= 0 && tx_log_[n].t > until) break;
    out[n] = tx_log_[n];
  }
  tx_log_.erase(tx_log_.begin(), tx_log_.begin() + (long)n);
  return n;
}

std::map<std::string, int64_t> AvrBoard::uart_info() const {
  std::map<std::string, int64_t> d;
  uint32_t baud = uart_baud();
  d["baud"] = baud;
  d["byte_ns"] = baud ? t_of(byte_cycles()) : 0;
  d["rx_buffer"] = 2;            // UDR0's receive FIFO (the firmware's own ring is in its RAM)
  d["rx_capacity"] = 2;
  d["tx_buffer"] = 1;            // UDR0 (+ the shift register)
  d["tx_capacity"] = 1;
  d["rx_pending"] = (int64_t)uart_fifo_get_read_size(&uart_->input);
  d["tx_queued"] = udr_full_ ? 1 : 0;
  d["tx_busy_until_ns"] = t_of(shift_end_);
  d["rx_overflows"] = (int64_t)rx_overflows_;
  d["rx_bytes"] = (int64_t)rx_bytes_;
  d["rx_dropped_closed"] = (int64_t)rx_dropped_closed_;
  d["tx_bytes"] = (int64_t)tx_bytes_;
  d["tx_overruns"] = (int64_t)tx_overruns_;
  return d;
}

std::map<std::string, int64_t> AvrBoard::stats() const {
  std::map<std::string, int64_t> d;
  d["cycles"] = (int64_t)avr_->cycle;
  d["steps"] = (int64_t)steps_;
  d["watch_stops"] = (int64_t)watch_stops_;
  d["late_edges"] = (int64_t)late_edges_;
  d["late_uart"] = (int64_t)late_uart_;
  d["events"] = (int64_t)inputs_applied_;
  d["events_pending"] = (int64_t)inputs_.size();
  d["crashed"] = crash_.empty() ? 0 : 1;
  d["simavr_warnings"] = log_.warnings;
  d["isr_calls"] = log_.isr_entries;
  d["interrupts_enabled"] = avr_->sreg[S_I] ? 1 : 0;
  // the native boards' fast-forward counters, for uniform summaries: none here
  d["fast_forward"] = 0;
  d["passes_skipped"] = 0;
  return d;
}

}  // namespace simavr
}  // namespace rtod
