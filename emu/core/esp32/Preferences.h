// Preferences.h - arduino-esp32's Preferences (NVS key/value storage) on
// the rig: namespaces of typed keys kept per board in the emulator across
// reboots (ESP.restart), lost with the board (a new Board is a new chip).
// Limits as NVS's: names and keys of at most 15 characters, a read of a key
// stored with another type fails (returns the default).
#pragma once
#include <stddef.h>
#include <stdint.h>
#include <math.h>

#include "WString.h"

typedef enum { PT_I8, PT_U8, PT_I16, PT_U16, PT_I32, PT_U32, PT_I64, PT_U64, PT_STR, PT_BLOB, PT_INVALID } PreferenceType;

class Preferences {
 public:
  Preferences() = default;
  ~Preferences() { end(); }
  bool begin(const char* name, bool readOnly = false, const char* partition_label = nullptr);
  void end();
  bool clear();
  bool remove(const char* key);
  size_t putChar(const char* key, int8_t value);
  size_t putUChar(const char* key, uint8_t value);
  size_t putShort(const char* key, int16_t value);
  size_t putUShort(const char* key, uint16_t value);
  size_t putInt(const char* key, int32_t value);
  size_t putUInt(const char* key, uint32_t value);
  size_t putLong(const char* key, int32_t value) { return putInt(key, value); }
  size_t putULong(const char* key, uint32_t value) { return putUInt(key, value); }
  size_t putLong64(const char* key, int64_t value);
  size_t putULong64(const char* key, uint64_t value);
  size_t putFloat(const char* key, float value);
  size_t putDouble(const char* key, double value);
  size_t putBool(const char* key, bool value) { return putUChar(key, value ? 1 : 0); }
  size_t putString(const char* key, const char* value);
  size_t putString(const char* key, String value) { return putString(key, value.c_str()); }
  size_t putBytes(const char* key, const void* value, size_t len);
  // the typed put of arduino-esp32 3.x (StartCounter uses it)
  size_t put(const char* key, int8_t v) { return putChar(key, v); }
  size_t put(const char* key, uint8_t v) { return putUChar(key, v); }
  size_t put(const char* key, int16_t v) { return putShort(key, v); }
  size_t put(const char* key, uint16_t v) { return putUShort(key, v); }
  size_t put(const char* key, int32_t v) { return putInt(key, v); }
  size_t put(const char* key, uint32_t v) { return putUInt(key, v); }
  size_t put(const char* key, int64_t v) { return putLong64(key, v); }
  size_t put(const char* key, uint64_t v) { return putULong64(key, v); }
  size_t put(const char* key, float v) { return putFloat(key, v); }
  size_t put(const char* key, double v) { return putDouble(key, v); }
  size_t put(const char* key, bool v) { return putBool(key, v); }
  size_t put(const char* key, const char* v) { return putString(key, v); }
  size_t put(const char* key, const String& v) { return putString(key, v.c_str()); }

  bool isKey(const char* key);
  PreferenceType getType(const char* key);
  int8_t getChar(const char* key, int8_t defaultValue = 0);
  uint8_t getUChar(const char* key, uint8_t defaultValue = 0);
  int16_t getShort(const char* key, int16_t defaultValue = 0);
  uint16_t getUShort(const char* key, uint16_t defaultValue = 0);
  int32_t getInt(const char* key, int32_t defaultValue = 0);
  uint32_t getUInt(const char* key, uint32_t defaultValue = 0);
  int32_t getLong(const char* key, int32_t defaultValue = 0) { return getInt(key, defaultValue); }
  uint32_t getULong(const char* key, uint32_t defaultValue = 0) { return getUInt(key, defaultValue); }
  int64_t getLong64(const char* key, int64_t defaultValue = 0);
  uint64_t getULong64(const char* key, uint64_t defaultValue = 0);
  float getFloat(const char* key, float defaultValue = NAN);
  double getDouble(const char* key, double defaultValue = NAN);
  bool getBool(const char* key, bool defaultValue = false) { return getUChar(key, defaultValue ? 1 : 0) == 1; }
  size_t getString(const char* key, char* value, size_t maxLen);
  String getString(const char* key, String defaultValue = String());
  size_t getBytesLength(const char* key);
  size_t getBytes(const char* key, void* buf, size_t maxLen);
  size_t freeEntries();

 private:
  int ns_ = -1;   // namespace index in the board's store, -1: not begun
  bool read_only_ = false;
};
