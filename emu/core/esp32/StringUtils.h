// StringUtils.h - arduino-esp32 3.x's 64-bit number to text helpers.
#pragma once
#include <stdint.h>
#include <stdio.h>
#include "WString.h"
inline char* u64_to_str(uint64_t v, char* buf) { snprintf(buf, 21, "%llu", (unsigned long long)v); return buf; }
inline char* i64_to_str(int64_t v, char* buf) { snprintf(buf, 22, "%lld", (long long)v); return buf; }
inline String u64_to_String(uint64_t v) { char b[21]; return String(u64_to_str(v, b)); }
inline String i64_to_String(int64_t v) { char b[22]; return String(i64_to_str(v, b)); }
