// esp32_api.cpp - arduino-esp32's LEDC, hardware timers, analogWrite
// resolution, esp_timer and the WiFi extras on the HUZZAH32 board
// (esp32_api.h, esp_timer.h, WiFi.h), in virtual time.
//
// LEDC and analogWrite: a duty is logged as the rig's PWM pin event (kind
// 1), scaled to 0..255 from the channel's resolution, so the pin models read
// it as any analogWrite. Timers (hardware timers' alarms, esp_timer
// callbacks) are board timers (library_state.h schedule_call) run as ISRs at
// their instant (run_handler: isr_entry charged), deferred while interrupts
// are masked. No heap: fixed pools of 4 hardware timers (the ESP32 has 4)
// and 16 esp_timers.
#include <string.h>

#include "Arduino.h"
#include "WiFi.h"
#include "esp32_api.h"
#include "esp_mac.h"
#include "esp_timer.h"
#include "freertos/semphr.h"
#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

namespace {

// ------------------------------------------------------------------ PWM
const int kChannels = 16;
struct Ledc {
  uint32_t freq = 0;
  uint8_t bits = 8;
  int pin = -1;          // attached pin (2.x) or the 3.x pin
  uint32_t duty = 0;
  bool used = false;
};
// The tables of this file (LEDC, timers, fades) are core state changed only
// after a mutate() (RTOD_CORE_STATE, rtod_core.h): outside the memory the
// fast-forward compares (2.1 KB).
Ledc ledc[kChannels] RTOD_CORE_STATE;
int8_t pin_channel[40] RTOD_CORE_STATE;   // 3.x: channel of a pin attached with ledcAttach, -1 none (set on first use)
bool pin_map_ready RTOD_CORE_STATE = false;
uint8_t aw_bits[40] RTOD_CORE_STATE;      // analogWrite resolution per pin (0 = the default 8)

void map_ready() {
  if (!pin_map_ready) {
    mutate();   // the first use (from a query too) sets the table up
    memset(pin_channel, -1, sizeof(pin_channel));
    pin_map_ready = true;
  }
}

void pwm_event(int pin, uint32_t duty, uint8_t bits) {
  if (pin < 0 || pin >= kNumPins) return;
  uint32_t max = bits >= 32 ? 0xffffffffu : ((1u << bits) - 1);
  uint32_t d = duty > max ? max : duty;
  int v = max ? (int)(((uint64_t)d * 255 + max / 2) / max) : 0;
  Pin& p = g.pins[pin];
  mutate();
  if (p.mode != RM_OUTPUT) {
    p.mode = RM_OUTPUT;
    log_pin(pin, K_MODE, RM_OUTPUT);
  }
  if (!p.pwm_on || p.pwm != (uint8_t)v) {
    p.pwm_on = true;
    p.pwm = (uint8_t)v;
    log_pin(pin, K_PWM, v);
  }
}

int channel_of(uint8_t x) {   // ledcWrite's argument: a 3.x pin, else a 2.x channel
  map_ready();
  if (x < 40 && pin_channel[x] >= 0) return pin_channel[x];
  return x < kChannels ? x : -1;
}

// --------------------------------------------------------------- timers
void deferred_service();
bool pending_any RTOD_CORE_STATE = false;

void run_or_defer(bool& pending, void (*fn)()) {
  if (g.irq_enabled && !g.in_isr) {
    run_handler(fn);
  } else {
    pending = true;
    pending_any = true;
    vector_service = deferred_service;
  }
}

}  // namespace

struct rtod_hw_timer {
  bool used = false, running = false, alarm_on = false, autoreload = false;
  uint64_t freq = 1000000;                 // counter ticks per second
  uint64_t base_count = 0, base_t = 0;     // count at base_t (while running)
  uint64_t alarm = 0, reloads_left = 0;    // 0: unlimited
  bool limited = false;
  void (*fn)() = nullptr;
  void (*fn_arg)(void*) = nullptr;
  void* arg = nullptr;
  uint32_t gen = 0;
  bool pending = false;
};

namespace {

rtod_hw_timer hw[4] RTOD_CORE_STATE;
rtod_hw_timer* current_hw RTOD_CORE_STATE = nullptr;

uint64_t count_now(const rtod_hw_timer& t) {
  if (!t.running) return t.base_count;
  return t.base_count + (uint64_t)((unsigned __int128)(g.now - t.base_t) * t.freq / 1000000000ull);
}

void rebase(rtod_hw_timer& t) {
  t.base_count = count_now(t);
  t.base_t = g.now;
}

void hw_event(int idx, int gen);

void hw_schedule(rtod_hw_timer& t) {
  t.gen++;
  if (!t.running || !t.alarm_on || !(t.fn || t.fn_arg)) return;
  uint64_t c = count_now(t);
  if (t.alarm <= c) return;   // passed: an up counter does not meet it again (64 bits)
  uint64_t dt = (uint64_t)(((unsigned __int128)(t.alarm - t.base_count) * 1000000000ull + t.freq - 1) / t.freq);
  schedule_call(t.base_t + dt, hw_event, (int)(&t - hw), (int)t.gen);
}

void call_hw() {
  rtod_hw_timer* t = current_hw;
  if (t->fn) t->fn();
  else if (t->fn_arg) t->fn_arg(t->arg);
}

void hw_fire(rtod_hw_timer& t) {
  current_hw = &t;
  run_or_defer(t.pending, call_hw);
}

void hw_event(int idx, int gen) {
  rtod_hw_timer& t = hw[idx];
  if ((uint32_t)gen != t.gen) return;
  mutate();
  if (t.autoreload) {   // the counter restarts from 0 at the alarm
    t.base_count = 0;
    t.base_t = g.now;
    if (t.limited && t.reloads_left > 0 && --t.reloads_left == 0) t.alarm_on = false;
  } else {
    t.alarm_on = false;
    rebase(t);
  }
  hw_schedule(t);
  hw_fire(t);
}

// esp_timer
struct EspTimer {
  bool used = false, active = false, periodic = false;
  esp_timer_cb_t cb = nullptr;
  void* arg = nullptr;
  uint64_t period_ns = 0, due = 0;
  uint32_t gen = 0;
  bool pending = false;
};
EspTimer et[16] RTOD_CORE_STATE;
EspTimer* current_et RTOD_CORE_STATE = nullptr;

void call_et() { current_et->cb(current_et->arg); }

void et_event(int idx, int gen) {
  EspTimer& t = et[idx];
  if ((uint32_t)gen != t.gen || !t.active) return;
  mutate();
  if (t.periodic) {
    t.due += t.period_ns;
    schedule_call(t.due, et_event, idx, (int)t.gen);
  } else {
    t.active = false;
  }
  current_et = &t;
  run_or_defer(t.pending, call_et);
}

struct Fade {
  uint32_t target = 0;
  void (*fn)() = nullptr;
  void (*fn_arg)(void*) = nullptr;
  void* arg = nullptr;
  uint32_t gen = 0;
  bool pending = false;
};
Fade fades[kChannels] RTOD_CORE_STATE;
Fade* current_fade RTOD_CORE_STATE = nullptr;

void call_fade() {
  if (current_fade->fn) current_fade->fn();
  else if (current_fade->fn_arg) current_fade->fn_arg(current_fade->arg);
}

void deferred_service() {
  if (!pending_any) return;
  mutate();   // a deferred handler runs now (interrupts are enabled here): before the flags change
  pending_any = false;
  for (auto& t : hw)
    if (t.pending && g.irq_enabled && !g.in_isr) {
      t.pending = false;
      current_hw = &t;
      run_handler(call_hw);
    }
  for (auto& t : et)
    if (t.pending && g.irq_enabled && !g.in_isr) {
      t.pending = false;
      current_et = &t;
      run_handler(call_et);
    }
  for (auto& f : fades)
    if (f.pending && g.irq_enabled && !g.in_isr) {
      f.pending = false;
      current_fade = &f;
      run_handler(call_fade);
    }
  for (auto& f : fades) pending_any |= f.pending;
  for (auto& t : hw) pending_any |= t.pending;
  for (auto& t : et) pending_any |= t.pending;
}

void charge_call() { charge(C_attach_interrupt); }   // a driver call: as attachInterrupt

}  // namespace

// ------------------------------------------------------------------ LEDC
uint32_t ledcSetup(uint8_t channel, uint32_t freq, uint8_t bits) {
  charge_call();
  if (channel >= kChannels || bits == 0 || bits > 20 || freq == 0) return 0;
  // the LEDC timer divides the 80 MHz APB clock (or the 1 MHz REF_TICK for
  // low frequencies) by a divider of 10 integer and 8 fractional bits:
  // freq << bits must leave a divider in [1, 1024)
  bool feasible = false;
  for (uint64_t clk : {80000000ull, 1000000ull}) {
    uint64_t div = (clk << 8) / ((uint64_t)freq << bits);
    if (div >= 256 && div < (1ull << 18)) feasible = true;
  }
  if (!feasible) return 0;
  mutate();
  ledc[channel].freq = freq;
  ledc[channel].bits = bits;
  ledc[channel].used = true;
  return freq;
}

void ledcAttachPin(uint8_t pin, uint8_t channel) {
  charge_call();
  if (channel >= kChannels || pin >= kNumPins) return;
  mutate();
  ledc[channel].pin = pin;
  pwm_event(pin, ledc[channel].duty, ledc[channel].bits);
}

void ledcDetachPin(uint8_t pin) {
  charge_call();
  for (auto& c : ledc)
    if (c.pin == pin) {
      mutate();
      c.pin = -1;
    }
}

bool ledcAttachChannel(uint8_t pin, uint32_t freq, uint8_t bits, uint8_t channel) {
  map_ready();
  if (pin >= kNumPins || !ledcSetup(channel, freq, bits)) return false;
  ledcAttachPin(pin, channel);
  pin_channel[pin] = (int8_t)channel;
  return true;
}

bool ledcAttach(uint8_t pin, uint32_t freq, uint8_t bits) {
  map_ready();
  if (pin < 40 && pin_channel[pin] >= 0) return ledcAttachChannel(pin, freq, bits, (uint8_t)pin_channel[pin]);
  for (int c = 0; c < kChannels; c++)   // the first free channel, as 3.x allocates them
    if (!ledc[c].used) return ledcAttachChannel(pin, freq, bits, (uint8_t)c);
  charge_call();
  return false;
}

bool ledcDetach(uint8_t pin) {
  map_ready();
  if (pin >= 40 || pin_channel[pin] < 0) return false;
  mutate();
  ledc[pin_channel[pin]] = Ledc();
  pin_channel[pin] = -1;
  ledcDetachPin(pin);
  return true;
}

static bool write_channel(int c, uint32_t duty) {
  charge(C_analog_write);
  if (c < 0 || c >= kChannels || !ledc[c].used) return false;
  mutate();
  ledc[c].duty = duty;
  map_ready();
  bool any = false;
  for (int pin = 0; pin < kNumPins; pin++)   // 3.x: every pin attached to the channel
    if (pin_channel[pin] == c) {
      pwm_event(pin, duty, ledc[c].bits);
      any = true;
    }
  if (!any && ledc[c].pin >= 0) pwm_event(ledc[c].pin, duty, ledc[c].bits);   // 2.x ledcAttachPin
  return true;
}

bool ledcWrite(uint8_t x, uint32_t duty) { return write_channel(channel_of(x), duty); }
bool ledcWriteChannel(uint8_t channel, uint32_t duty) { return write_channel(channel, duty); }

uint32_t ledcRead(uint8_t x) {
  int c = channel_of(x);
  return c >= 0 ? ledc[c].duty : 0;
}

uint32_t ledcReadFreq(uint8_t x) {
  int c = channel_of(x);
  return c >= 0 && ledc[c].duty ? ledc[c].freq : 0;
}

uint32_t ledcChangeFrequency(uint8_t x, uint32_t freq, uint8_t bits) {
  int c = channel_of(x);
  if (c < 0 || !ledc[c].used) return 0;
  return ledcSetup((uint8_t)c, freq, bits);
}

uint32_t ledcWriteTone(uint8_t x, uint32_t freq) {
  int c = channel_of(x);
  if (c < 0 || !ledc[c].used) return 0;
  if (freq == 0) {
    ledcWrite(x, 0);
    return 0;
  }
  ledcSetup((uint8_t)c, freq, 10);
  ledcWrite(x, 0x1FF);   // 50 % at 10 bits, as arduino-esp32
  return freq;
}

// ------------------------------------------------------- analogWrite
void analogWriteResolution(uint8_t bits) {
  if (bits < 1 || bits > 16) return;
  mutate();
  for (auto& b : aw_bits) b = bits;
}

bool analogWriteResolution(uint8_t pin, uint8_t bits) {
  if (pin >= 40 || bits < 1 || bits > 16) return false;
  mutate();
  aw_bits[pin] = bits;
  return true;
}

void analogWriteFrequency(uint32_t) {}   // the rig's PWM events carry the duty only
bool analogWriteFrequency(uint8_t pin, uint32_t) { return pin < 40; }

int rtod_esp32_pwm_duty(uint8_t pin, int value) {
  map_ready();
  if (pin < 40 && pin_channel[pin] < 0)   // analogWrite takes a LEDC channel for the pin (1 kHz), as 3.x
    for (int c = 0; c < kChannels; c++)
      if (!ledc[c].used) {
        mutate();   // (analogWrite's own comes after this)
        ledc[c].used = true;
        ledc[c].freq = 1000;
        ledc[c].bits = 8;
        pin_channel[pin] = (int8_t)c;
        break;
      }
  uint8_t bits = pin < 40 && aw_bits[pin] ? aw_bits[pin] : 8;
  if (bits == 8) return value;
  uint32_t max = (1u << bits) - 1;
  uint32_t v = value < 0 ? 0 : ((uint32_t)value > max ? max : (uint32_t)value);
  return (int)(((uint64_t)v * 255 + max / 2) / max);
}

// ------------------------------------------------------------ LEDC fades
namespace {
void fade_end(int c, int gen) {
  Fade& f = fades[c];
  if ((uint32_t)gen != f.gen) return;
  mutate();
  write_channel(c, f.target);
  if (f.fn || f.fn_arg) {
    current_fade = &f;
    run_or_defer(f.pending, call_fade);
  }
}

bool fade(uint8_t pin, uint32_t start, uint32_t target, int ms, void (*fn)(), void (*fn_arg)(void*), void* arg) {
  int c = channel_of(pin);
  if (c < 0 || !ledc[c].used || ms < 0) {
    charge_call();
    return false;
  }
  uint32_t max = (1u << ledc[c].bits);   // the duty may be 2^bits (fully on)
  if (start > max || target > max) {
    charge_call();
    return false;
  }
  write_channel(c, start);
  Fade& f = fades[c];
  f.gen++;
  f.target = target;
  f.fn = fn;
  f.fn_arg = fn_arg;
  f.arg = arg;
  schedule_call(g.now + (uint64_t)ms * 1000000ull, fade_end, c, (int)f.gen);
  return true;
}
}  // namespace

bool ledcFade(uint8_t pin, uint32_t start, uint32_t target, int ms) {
  return fade(pin, start, target, ms, nullptr, nullptr, nullptr);
}
bool ledcFadeWithInterrupt(uint8_t pin, uint32_t start, uint32_t target, int ms, void (*fn)(void)) {
  return fade(pin, start, target, ms, fn, nullptr, nullptr);
}
bool ledcFadeWithInterruptArg(uint8_t pin, uint32_t start, uint32_t target, int ms, void (*fn)(void*), void* arg) {
  return fade(pin, start, target, ms, nullptr, fn, arg);
}
int8_t analogGetChannel(uint8_t pin) {
  map_ready();
  return pin < 40 ? pin_channel[pin] : -1;
}

// ------------------------------------------------------ hardware timers
static hw_timer_t* timer_alloc(uint64_t freq) {
  charge_call();
  for (auto& t : hw)
    if (!t.used) {
      mutate();
      t = rtod_hw_timer();
      t.used = true;
      t.freq = freq ? freq : 1;
      t.running = true;
      t.base_t = g.now;
      return &t;
    }
  return nullptr;
}

hw_timer_t* timerBegin(uint32_t frequency) { return frequency ? timer_alloc(frequency) : nullptr; }
hw_timer_t* timerBegin(uint8_t num, uint16_t divider, bool countUp) {
  if (num >= 4 || divider < 2 || !countUp) return nullptr;   // a down counter is not modelled
  if (hw[num].used) return nullptr;
  return timer_alloc(80000000ull / divider);   // APB clock 80 MHz
}
void timerEnd(hw_timer_t* t) {
  if (!t) return;
  mutate();
  t->gen++;
  *t = rtod_hw_timer();
}
void timerStart(hw_timer_t* t) {
  if (!t || t->running) return;
  mutate();
  t->running = true;
  t->base_t = g.now;
  hw_schedule(*t);
}
void timerStop(hw_timer_t* t) {
  if (!t || !t->running) return;
  mutate();
  rebase(*t);
  t->running = false;
  hw_schedule(*t);
}
void timerWrite(hw_timer_t* t, uint64_t v) {
  if (!t) return;
  mutate();
  t->base_count = v;
  t->base_t = g.now;
  hw_schedule(*t);
}
void timerRestart(hw_timer_t* t) { timerWrite(t, 0); }
uint64_t timerRead(hw_timer_t* t) {
  charge(C_micros);
  return t ? count_now(*t) : 0;
}
uint64_t timerReadMicros(hw_timer_t* t) { return t ? timerRead(t) * 1000000ull / t->freq : 0; }
uint64_t timerReadMilis(hw_timer_t* t) { return t ? timerRead(t) * 1000ull / t->freq : 0; }
double timerReadSeconds(hw_timer_t* t) { return t ? (double)timerRead(t) / (double)t->freq : 0.0; }
uint32_t timerGetFrequency(hw_timer_t* t) { return t ? (uint32_t)t->freq : 0; }
void timerAttachInterrupt(hw_timer_t* t, void (*fn)(void)) {
  charge_call();
  if (!t) return;
  mutate();
  t->fn = fn;
  t->fn_arg = nullptr;
  hw_schedule(*t);
}
void timerAttachInterrupt(hw_timer_t* t, void (*fn)(void), bool) { timerAttachInterrupt(t, fn); }
void timerAttachInterruptArg(hw_timer_t* t, void (*fn)(void*), void* arg) {
  charge_call();
  if (!t) return;
  mutate();
  t->fn = nullptr;
  t->fn_arg = fn;
  t->arg = arg;
  hw_schedule(*t);
}
void timerDetachInterrupt(hw_timer_t* t) {
  if (!t) return;
  mutate();
  t->fn = nullptr;
  t->fn_arg = nullptr;
  hw_schedule(*t);
}
void timerAlarm(hw_timer_t* t, uint64_t alarm, bool autoreload, uint64_t reload_count) {
  charge_call();
  if (!t) return;
  mutate();
  t->alarm = alarm;
  t->autoreload = autoreload;
  t->limited = reload_count != 0;
  t->reloads_left = reload_count;
  t->alarm_on = true;
  hw_schedule(*t);
}
void timerAlarmWrite(hw_timer_t* t, uint64_t alarm, bool autoreload) {
  if (!t) return;
  mutate();
  t->alarm = alarm;
  t->autoreload = autoreload;
  t->limited = false;
  hw_schedule(*t);
}
void timerAlarmEnable(hw_timer_t* t) {
  if (!t) return;
  mutate();
  t->alarm_on = true;
  hw_schedule(*t);
}
void timerAlarmDisable(hw_timer_t* t) {
  if (!t) return;
  mutate();
  t->alarm_on = false;
  hw_schedule(*t);
}
bool timerAlarmEnabled(hw_timer_t* t) { return t && t->alarm_on; }

// ------------------------------------------------------------ esp_timer
int64_t esp_timer_get_time(void) {
  uint64_t t = g.now;
  charge(C_micros);
  return (int64_t)(t / 1000ull);
}

esp_err_t esp_timer_create(const esp_timer_create_args_t* args, esp_timer_handle_t* out) {
  if (!args || !args->callback || !out) return ESP_ERR_INVALID_ARG;
  for (int i = 0; i < 16; i++)
    if (!et[i].used) {
      mutate();
      et[i] = EspTimer();
      et[i].used = true;
      et[i].cb = args->callback;
      et[i].arg = args->arg;
      *out = (esp_timer_handle_t)(uintptr_t)(i + 1);
      return ESP_OK;
    }
  return ESP_ERR_NO_MEM;
}

static EspTimer* et_of(esp_timer_handle_t h) {
  uintptr_t i = (uintptr_t)h;
  return i >= 1 && i <= 16 && et[i - 1].used ? &et[i - 1] : nullptr;
}

static esp_err_t et_start(esp_timer_handle_t h, uint64_t us, bool periodic) {
  EspTimer* t = et_of(h);
  if (!t) return ESP_ERR_INVALID_ARG;
  if (t->active) return ESP_ERR_INVALID_STATE;
  if (periodic && us == 0) return ESP_ERR_INVALID_ARG;
  mutate();
  t->active = true;
  t->periodic = periodic;
  t->period_ns = us * 1000ull;
  t->due = g.now + us * 1000ull;
  t->gen++;
  schedule_call(t->due, et_event, (int)(t - et), (int)t->gen);
  charge_call();
  return ESP_OK;
}

esp_err_t esp_timer_start_once(esp_timer_handle_t h, uint64_t us) { return et_start(h, us, false); }
esp_err_t esp_timer_start_periodic(esp_timer_handle_t h, uint64_t us) { return et_start(h, us, true); }
esp_err_t esp_timer_stop(esp_timer_handle_t h) {
  EspTimer* t = et_of(h);
  if (!t) return ESP_ERR_INVALID_ARG;
  if (!t->active) return ESP_ERR_INVALID_STATE;
  mutate();
  t->active = false;
  t->gen++;
  return ESP_OK;
}
esp_err_t esp_timer_restart(esp_timer_handle_t h, uint64_t us) {
  EspTimer* t = et_of(h);
  if (!t || !t->active) return t ? ESP_ERR_INVALID_STATE : ESP_ERR_INVALID_ARG;
  bool periodic = t->periodic;
  esp_timer_stop(h);
  return et_start(h, us, periodic);
}
esp_err_t esp_timer_delete(esp_timer_handle_t h) {
  EspTimer* t = et_of(h);
  if (!t) return ESP_ERR_INVALID_ARG;
  if (t->active) return ESP_ERR_INVALID_STATE;
  mutate();
  *t = EspTimer();
  return ESP_OK;
}
bool esp_timer_is_active(esp_timer_handle_t h) {
  EspTimer* t = et_of(h);
  return t && t->active;
}

// ------------------------------------------------------------ WiFi extras
// The rig has no radio model: a connected station reports a fixed RSSI of
// -55 dBm (0 when not connected, as arduino-esp32), and the board's MAC is
// fixed (Espressif's OUI 24:0A:C4, station; the AP's is one more, as the
// ESP32 derives it).
static const uint8_t kMac[6] = {0x24, 0x0A, 0xC4, 0x00, 0x00, 0x01};

int8_t WiFiClass::RSSI() {
  charge(C_wifi_call);
  return g.wifi.link && (g.wifi.mode & 1) ? -55 : 0;
}

uint8_t* WiFiClass::macAddress(uint8_t* mac) {
  charge(C_wifi_call);
  memcpy(mac, kMac, 6);
  return mac;
}

static String mac_text(int add) {
  char buf[18];
  snprintf(buf, sizeof(buf), "%02X:%02X:%02X:%02X:%02X:%02X", kMac[0], kMac[1], kMac[2], kMac[3], kMac[4],
           kMac[5] + add);
  return String(buf);
}

String WiFiClass::macAddress() {
  charge(C_wifi_call);
  return mac_text(0);
}

String WiFiClass::softAPmacAddress() {
  charge(C_wifi_call);
  return mac_text(1);
}

String WiFiClass::SSID() {
  charge(C_wifi_call);
  return String(g.wifi.link ? g.wifi.sta_ssid.c_str() : "");
}

// --------------------------------------------------------------- MAC
esp_err_t esp_read_mac(uint8_t* mac, esp_mac_type_t type) {
  if (!mac) return ESP_ERR_INVALID_ARG;
  memcpy(mac, kMac, 6);
  if (type == ESP_MAC_WIFI_SOFTAP) mac[5] += 1;
  else if (type == ESP_MAC_BT) mac[5] += 2;
  else if (type == ESP_MAC_ETH) mac[5] += 3;
  else if (type == ESP_MAC_IEEE802154 || type == ESP_MAC_EFUSE_EXT) return ESP_ERR_INVALID_ARG;   // no 802.15.4 on the ESP32
  return ESP_OK;
}
esp_err_t esp_efuse_mac_get_default(uint8_t* mac) { return esp_read_mac(mac, ESP_MAC_BASE); }
esp_err_t esp_base_mac_addr_get(uint8_t* mac) { return esp_read_mac(mac, ESP_MAC_BASE); }

// ------------------------------------------------- FreeRTOS queues
// One task (loopTask) and ISRs: a blocking call waits in virtual time
// (wait_until) for an ISR to change the queue, or for its ticks (1 ms).
struct rtod_queue {
  UBaseType_t length = 0, item = 0, count = 0, head = 0;
  uint8_t* data = nullptr;
};

QueueHandle_t xQueueCreate(UBaseType_t length, UBaseType_t item_size) {
  if (length == 0) return nullptr;
  mutate();
  rtod_queue* q = new rtod_queue();
  q->length = length;
  q->item = item_size;
  if (item_size) q->data = new uint8_t[(size_t)length * item_size];
  charge_call();
  return q;
}

SemaphoreHandle_t xSemaphoreCreateCounting(UBaseType_t max, UBaseType_t initial) {
  QueueHandle_t q = xQueueCreate(max, 0);
  if (q) q->count = initial > max ? max : initial;
  return q;
}

void vQueueDelete(QueueHandle_t q) {
  if (!q) return;
  mutate();
  delete[] q->data;
  delete q;
}

static bool put(QueueHandle_t q, const void* item, BaseType_t pos) {
  if (q->count >= q->length) {
    if (pos != queueOVERWRITE) return false;
    q->count = 0;   // overwrite: a queue of one item
  }
  mutate();
  if (q->item && item) {
    UBaseType_t slot = pos == queueSEND_TO_FRONT ? (q->head + q->length - 1) % q->length
                                                  : (q->head + q->count) % q->length;
    memcpy(q->data + (size_t)slot * q->item, item, q->item);
    if (pos == queueSEND_TO_FRONT) q->head = slot;
  }
  q->count++;
  return true;
}

static bool get(QueueHandle_t q, void* buf, bool remove) {
  if (q->count == 0) return false;
  mutate();
  if (q->item && buf) memcpy(buf, q->data + (size_t)q->head * q->item, q->item);
  if (remove) {
    q->head = (q->head + 1) % q->length;
    q->count--;
  }
  return true;
}

static uint64_t deadline_of(TickType_t wait) {
  return wait == portMAX_DELAY ? kNever : g.now + (uint64_t)wait * portTICK_PERIOD_MS * 1000000ull;
}

BaseType_t xQueueGenericSend(QueueHandle_t q, const void* item, TickType_t wait, BaseType_t pos) {
  if (!q) return pdFAIL;
  charge(C_yield);
  if (put(q, item, pos)) return pdPASS;
  if (wait == 0) return errQUEUE_FULL;
  if (g.in_isr) throw FirmwareError("xQueueSend with a wait inside an ISR (use xQueueSendFromISR)");
  wait_until(deadline_of(wait), [q] { return q->count < q->length; });
  return put(q, item, pos) ? pdPASS : errQUEUE_FULL;
}

BaseType_t xQueueGenericSendFromISR(QueueHandle_t q, const void* item, BaseType_t* woken, BaseType_t pos) {
  if (woken) *woken = pdFALSE;
  return q && put(q, item, pos) ? pdPASS : errQUEUE_FULL;
}

static BaseType_t receive(QueueHandle_t q, void* buf, TickType_t wait, bool remove) {
  if (!q) return pdFAIL;
  charge(C_yield);
  if (get(q, buf, remove)) return pdPASS;
  if (wait == 0) return errQUEUE_EMPTY;
  if (g.in_isr) throw FirmwareError("xQueueReceive/xSemaphoreTake with a wait inside an ISR");
  wait_until(deadline_of(wait), [q] { return q->count > 0; });
  return get(q, buf, remove) ? pdPASS : errQUEUE_EMPTY;
}

BaseType_t xQueueReceive(QueueHandle_t q, void* buf, TickType_t wait) { return receive(q, buf, wait, true); }
BaseType_t xQueuePeek(QueueHandle_t q, void* buf, TickType_t wait) { return receive(q, buf, wait, false); }
BaseType_t xQueueReceiveFromISR(QueueHandle_t q, void* buf, BaseType_t* woken) {
  if (woken) *woken = pdFALSE;
  return q && get(q, buf, true) ? pdPASS : errQUEUE_EMPTY;
}
UBaseType_t uxQueueMessagesWaiting(QueueHandle_t q) { return q ? q->count : 0; }
UBaseType_t uxQueueMessagesWaitingFromISR(QueueHandle_t q) { return q ? q->count : 0; }
UBaseType_t uxQueueSpacesAvailable(QueueHandle_t q) { return q ? q->length - q->count : 0; }
BaseType_t xQueueReset(QueueHandle_t q) {
  if (!q) return pdFAIL;
  mutate();
  q->count = q->head = 0;
  return pdPASS;
}
