// restart.cpp - ESP.restart() / esp_restart(): the board reboots in the
// emulator. A reboot is what the chip's software reset does to the
// firmware: its memory (.data/.bss, the core's objects) back to the image
// at power-on, the global constructors run again, then setup(); the heap of
// the previous run is abandoned. Outputs float (pins back to INPUT), the
// UARTs and WiFi are off, the firmware's timers and tasks are gone, ISRs
// detached. What the reboot keeps: the rig's inputs and the board's clock
// (virtual time goes on), bytes already sent, the EEPROM emulation (flash)
// and Preferences (NVS: below). Also: EspClass, esp_reset_reason.
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)

#include <sys/mman.h>

#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "Arduino.h"
#include "Esp.h"
#include "Preferences.h"
#include "esp_mac.h"

EspClass ESP;

namespace rtod {
void tasks_forget();   // tasks.cpp: the task stacks of the run that ends (a reboot)

namespace {
// On the heap, made before the image is kept (their pointers are part of
// it, so a restore keeps them): the memory at power-on, the NVS store, the
// boot count.
struct Nvs {
  struct Entry {
    PreferenceType type;
    std::vector<uint8_t> bytes;
  };
  std::vector<std::string> names;                          // namespace index -> name
  std::vector<std::map<std::string, Entry>> spaces;
};
struct Persist {
  std::vector<uint8_t> image;
  Nvs nvs;
  uint32_t boots = 0;
  esp_reset_reason_t reason = ESP_RST_POWERON;
  // deep sleep's wakeup (kept across the reboot: the RTC controller's)
  bool wake_timer = false;
  uint64_t wake_us = 0;
  esp_sleep_wakeup_cause_t woke_by = ESP_SLEEP_WAKEUP_UNDEFINED;
};
Persist* P = nullptr;

// The firmware's writable memory, copied whole. In a sanitizer build (make
// test-asan) it holds ASan's redzones around every global, which the
// memcpy interceptor reports: there the copy is a plain byte loop without
// instrumentation (volatile, so that it is not turned back into memcpy).
#if defined(__SANITIZE_ADDRESS__)
__attribute__((no_sanitize_address)) static void copy_memory(void* dst, const void* src, size_t n) {
  volatile uint8_t* d = static_cast<volatile uint8_t*>(dst);
  const volatile uint8_t* s = static_cast<const volatile uint8_t*>(src);
  for (size_t i = 0; i < n; ++i) d[i] = s[i];
}
#else
static void copy_memory(void* dst, const void* src, size_t n) { memcpy(dst, src, n); }
#endif

void keep_image() {
  const auto& regions = firmware_memory();
  size_t total = 0;
  for (const auto& r : regions) total += r.second;
  P->image.resize(total);
  uint8_t* d = P->image.data();
  for (const auto& r : regions) {
    copy_memory(d, r.first, r.second);
    d += r.second;
  }
}

void restore_image() {
  const uint8_t* d = P->image.data();
  for (const auto& r : firmware_memory()) {
    copy_memory(r.first, d, r.second);
    d += r.second;
  }
}

// the board's state the firmware set, as the reset leaves it
void reset_board_state() {
  Board& b = g;
  for (int pin = 0; pin < kNumPins; pin++) {
    Pin& p = b.pins[pin];
    if (p.pwm_on) {
      p.pwm_on = false;
      p.pwm = 0;
    }
    if (p.mode != RM_INPUT) {
      p.mode = RM_INPUT;
      log_pin(pin, K_MODE, RM_INPUT);
    }
    b.irqs[pin] = Irq();
  }
  b.npending = 0;
  b.in_isr = false;
  b.irq_enabled = true;
  for (auto it = b.events.begin(); it != b.events.end();)   // the firmware's timers; inputs stay
    it = it->second.type == EV_CALL ? b.events.erase(it) : std::next(it);
  for (int u = 0; u < kNumUarts; u++) {
    b.uarts[u].baud = 0;
    b.uarts[u].rx.clear();
  }
  Wifi& w = b.wifi;
  w.mode = 0;
  w.ap_on = false;
  w.sta_wanted = false;
  w.need_reconnect = false;
  w.socks.clear();   // the sockets were the firmware's objects (constructed again)
  b.ff.win_valid = false;
  b.ff.prev_clean = false;
}
}  // namespace

void power_on_image() {
  if (!P) P = new Persist();
  if (!P->image.empty()) {   // a reboot: the image kept at power-on is in place again
    P->boots++;
    return;
  }
  P->boots = 1;
  keep_image();
}

// RTC_DATA_ATTR variables (esp32_extras.h): the section deep sleep keeps
extern "C" char __start_rtod_rtc_data[] __attribute__((weak, visibility("hidden")));
extern "C" char __stop_rtod_rtc_data[] __attribute__((weak, visibility("hidden")));

[[noreturn]] static void reboot(esp_reset_reason_t why, uint64_t sleep_until = 0) {
  if (g.in_isr) {   // from an ISR (a watchdog timer): the reset does not return to it
    g.in_isr = false;
  }
  mutate();
  charge(C_attach_interrupt);
  tasks_forget();
  reset_board_state();
  P->reason = why;
  if (why == ESP_RST_DEEPSLEEP) {
    // asleep: nothing runs, inputs still arrive; then the RTC memory survives
    wait_alone(sleep_until, [] { return false; });
    reset_board_state();   // what inputs did meanwhile stays in the pins, the ISRs are gone
  }
  std::vector<char> rtc;
  if (why == ESP_RST_DEEPSLEEP && __start_rtod_rtc_data && __stop_rtod_rtc_data > __start_rtod_rtc_data)
    rtc.assign(__start_rtod_rtc_data, __stop_rtod_rtc_data);
  restore_image();
  if (!rtc.empty()) memcpy(__start_rtod_rtc_data, rtc.data(), rtc.size());
  g.next_event_t = g.events.empty() ? kNever : g.events.begin()->first.first;
  update_wake();
  fiber_restart();
}
}  // namespace rtod

using namespace rtod;

// the firmware's global destructors: the chip never runs them (it has no
// exit, only reset and power-off), and at the process's exit they would run
// Arduino calls on a board that is gone (a destructor calling
// detachInterrupt crashed the process). Registered with no one: nothing of
// this module is destroyed at exit, however often a reboot runs the
// constructors.
__asm__(".hidden __cxa_atexit\n");   // the module's own calls bind here (see console.cpp)
extern "C" int __cxa_atexit(void (*)(void*), void*, void*) { return 0; }

void esp_restart(void) { reboot(ESP_RST_SW); }

// ---- deep sleep (esp32_extras.h)
esp_err_t esp_sleep_enable_timer_wakeup(uint64_t us) {
  if (!P) P = new Persist();
  mutate();
  P->wake_us = us;
  P->wake_timer = true;
  return 0;
}
esp_err_t esp_sleep_pd_config(esp_sleep_pd_domain_t d, esp_sleep_pd_option_t) {
  return d < ESP_PD_DOMAIN_MAX ? 0 : 0x102;   // ESP_ERR_INVALID_ARG
}
void esp_deep_sleep_start(void) {
  if (!P) P = new Persist();
  uint64_t until = P->wake_timer ? g.now + P->wake_us * 1000ull : kNever;
  P->woke_by = P->wake_timer ? ESP_SLEEP_WAKEUP_TIMER : ESP_SLEEP_WAKEUP_UNDEFINED;
  reboot(ESP_RST_DEEPSLEEP, until);
}
void esp_deep_sleep(uint64_t us) {
  esp_sleep_enable_timer_wakeup(us);
  esp_deep_sleep_start();
}
esp_sleep_wakeup_cause_t esp_sleep_get_wakeup_cause(void) {
  return P && P->reason == ESP_RST_DEEPSLEEP ? P->woke_by : ESP_SLEEP_WAKEUP_UNDEFINED;
}
// the ROM's view: CPU0 by the reset's cause, CPU1 started by CPU0
RESET_REASON rtc_get_reset_reason(int cpu) {
  if (cpu != 0) return EXT_CPU_RESET;
  switch (esp_reset_reason()) {
    case ESP_RST_SW: return SW_CPU_RESET;
    case ESP_RST_DEEPSLEEP: return DEEPSLEEP_RESET;
    default: return POWERON_RESET;
  }
}
void EspClass::restart() { reboot(ESP_RST_SW); }
esp_reset_reason_t esp_reset_reason(void) { return P ? P->reason : ESP_RST_POWERON; }
uint32_t EspClass::getBootCount() { return P ? P->boots : 1; }
uint64_t EspClass::getEfuseMac() {
  uint8_t mac[6];
  esp_efuse_mac_get_default(mac);
  uint64_t v = 0;
  for (int i = 5; i >= 0; i--) v = (v << 8) | mac[i];   // byte 0 lowest, as arduino-esp32
  return v;
}
uint32_t EspClass::getCycleCount() { return (uint32_t)(g.now * 240ull / 1000ull); }   // 240 MHz

// ------------------------------------------------------------ Preferences
static Nvs& nvs() {
  if (!P) P = new Persist();   // used from a global constructor: before power_on_image
  return P->nvs;
}
static bool name_ok(const char* s) { return s && *s && strlen(s) <= 15; }

bool Preferences::begin(const char* name, bool readOnly, const char*) {
  charge(C_attach_interrupt);
  if (ns_ >= 0 || !name_ok(name)) return false;
  mutate();
  Nvs& n = nvs();
  int idx = -1;
  for (size_t i = 0; i < n.names.size(); i++)
    if (n.names[i] == name) idx = (int)i;
  if (idx < 0) {
    if (readOnly) return false;   // NVS: a read-only open of a namespace that does not exist fails
    n.names.push_back(name);
    n.spaces.emplace_back();
    idx = (int)n.names.size() - 1;
  }
  ns_ = idx;
  read_only_ = readOnly;
  return true;
}
void Preferences::end() {
  if (ns_ < 0) return;
  mutate();
  ns_ = -1;
}
bool Preferences::clear() {
  if (ns_ < 0 || read_only_) return false;
  mutate();
  nvs().spaces[ns_].clear();
  return true;
}
bool Preferences::remove(const char* key) {
  if (ns_ < 0 || read_only_ || !key) return false;
  mutate();
  return nvs().spaces[ns_].erase(key) > 0;
}

static size_t put_raw(int ns, bool ro, const char* key, PreferenceType t, const void* v, size_t n) {
  charge(C_attach_interrupt);
  if (ns < 0 || ro || !name_ok(key)) return 0;
  if (t == PT_BLOB && n > 508000) return 0;   // larger than the NVS partition
  mutate();
  Nvs::Entry& e = nvs().spaces[ns][key];
  e.type = t;
  e.bytes.assign((const uint8_t*)v, (const uint8_t*)v + n);
  return n;
}
static const Nvs::Entry* find(int ns, const char* key, PreferenceType t) {
  charge(C_attach_interrupt);
  if (ns < 0 || !key) return nullptr;
  auto& sp = nvs().spaces[ns];
  auto it = sp.find(key);
  if (it == sp.end() || it->second.type != t) return nullptr;
  return &it->second;
}
template <class T>
static T get_num(int ns, const char* key, PreferenceType t, T dflt) {
  const Nvs::Entry* e = find(ns, key, t);
  if (!e || e->bytes.size() != sizeof(T)) return dflt;
  T v;
  memcpy(&v, e->bytes.data(), sizeof(T));
  return v;
}

size_t Preferences::putChar(const char* k, int8_t v) { return put_raw(ns_, read_only_, k, PT_I8, &v, 1); }
size_t Preferences::putUChar(const char* k, uint8_t v) { return put_raw(ns_, read_only_, k, PT_U8, &v, 1); }
size_t Preferences::putShort(const char* k, int16_t v) { return put_raw(ns_, read_only_, k, PT_I16, &v, 2); }
size_t Preferences::putUShort(const char* k, uint16_t v) { return put_raw(ns_, read_only_, k, PT_U16, &v, 2); }
size_t Preferences::putInt(const char* k, int32_t v) { return put_raw(ns_, read_only_, k, PT_I32, &v, 4); }
size_t Preferences::putUInt(const char* k, uint32_t v) { return put_raw(ns_, read_only_, k, PT_U32, &v, 4); }
size_t Preferences::putLong64(const char* k, int64_t v) { return put_raw(ns_, read_only_, k, PT_I64, &v, 8); }
size_t Preferences::putULong64(const char* k, uint64_t v) { return put_raw(ns_, read_only_, k, PT_U64, &v, 8); }
// arduino-esp32 stores float/double as blobs
size_t Preferences::putFloat(const char* k, float v) { return put_raw(ns_, read_only_, k, PT_BLOB, &v, sizeof(v)); }
size_t Preferences::putDouble(const char* k, double v) { return put_raw(ns_, read_only_, k, PT_BLOB, &v, sizeof(v)); }
size_t Preferences::putString(const char* k, const char* v) {
  if (!v) return 0;
  size_t n = strlen(v);
  return put_raw(ns_, read_only_, k, PT_STR, v, n + 1) ? n : 0;
}
size_t Preferences::putBytes(const char* k, const void* v, size_t n) {
  if (!v || !n) return 0;
  return put_raw(ns_, read_only_, k, PT_BLOB, v, n);
}

bool Preferences::isKey(const char* key) {
  if (ns_ < 0 || !key) return false;
  return nvs().spaces[ns_].count(key) > 0;
}
PreferenceType Preferences::getType(const char* key) {
  if (ns_ < 0 || !key) return PT_INVALID;
  auto& sp = nvs().spaces[ns_];
  auto it = sp.find(key);
  return it == sp.end() ? PT_INVALID : it->second.type;
}
int8_t Preferences::getChar(const char* k, int8_t d) { return get_num<int8_t>(ns_, k, PT_I8, d); }
uint8_t Preferences::getUChar(const char* k, uint8_t d) { return get_num<uint8_t>(ns_, k, PT_U8, d); }
int16_t Preferences::getShort(const char* k, int16_t d) { return get_num<int16_t>(ns_, k, PT_I16, d); }
uint16_t Preferences::getUShort(const char* k, uint16_t d) { return get_num<uint16_t>(ns_, k, PT_U16, d); }
int32_t Preferences::getInt(const char* k, int32_t d) { return get_num<int32_t>(ns_, k, PT_I32, d); }
uint32_t Preferences::getUInt(const char* k, uint32_t d) { return get_num<uint32_t>(ns_, k, PT_U32, d); }
int64_t Preferences::getLong64(const char* k, int64_t d) { return get_num<int64_t>(ns_, k, PT_I64, d); }
uint64_t Preferences::getULong64(const char* k, uint64_t d) { return get_num<uint64_t>(ns_, k, PT_U64, d); }
float Preferences::getFloat(const char* k, float d) { return get_num<float>(ns_, k, PT_BLOB, d); }
double Preferences::getDouble(const char* k, double d) { return get_num<double>(ns_, k, PT_BLOB, d); }
size_t Preferences::getString(const char* k, char* value, size_t maxLen) {
  const Nvs::Entry* e = find(ns_, k, PT_STR);
  if (!e || !value || maxLen < e->bytes.size()) return 0;
  memcpy(value, e->bytes.data(), e->bytes.size());
  return e->bytes.size();
}
String Preferences::getString(const char* k, String d) {
  const Nvs::Entry* e = find(ns_, k, PT_STR);
  if (!e) return d;
  return String((const char*)e->bytes.data());
}
size_t Preferences::getBytesLength(const char* k) {
  const Nvs::Entry* e = find(ns_, k, PT_BLOB);
  return e ? e->bytes.size() : 0;
}
size_t Preferences::getBytes(const char* k, void* buf, size_t maxLen) {
  const Nvs::Entry* e = find(ns_, k, PT_BLOB);
  if (!e || !buf || maxLen < e->bytes.size()) return 0;
  memcpy(buf, e->bytes.data(), e->bytes.size());
  return e->bytes.size();
}
// NVS entries of 32 bytes in the default 20 KiB partition (504 usable entries)
size_t Preferences::freeEntries() {
  size_t used = 0;
  for (const auto& sp : nvs().spaces)
    for (const auto& kv : sp) used += 1 + (kv.second.bytes.size() > 8 ? (kv.second.bytes.size() + 31) / 32 : 0);
  return used >= 504 ? 0 : 504 - used;
}

#endif
