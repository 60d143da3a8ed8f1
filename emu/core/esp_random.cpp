// esp_random.cpp - see esp_random.h.
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)
#include "esp_random.h"

// per board: each board is a private copy of its module (board.py); the
// rig seeds it before setup() (rtod::esp_random_seed)
static uint64_t esp_random_state = 0x5254'4f44'6573'7033ULL;   // "RTODesp3"

namespace rtod {
void esp_random_seed(uint64_t seed) { esp_random_state = seed ^ 0x5254'4f44'6573'7033ULL; }
}  // namespace rtod

extern "C" uint32_t esp_random(void) {
  if (rtod::g.ff.in_fiber) rtod::mutate();
  // splitmix64 (Steele, Lea, Flood 2014)
  uint64_t z = (esp_random_state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return (uint32_t)((z ^ (z >> 31)) >> 32);
}
#else
namespace rtod {
void esp_random_seed(uint64_t) {}   // no esp_random on this board
}  // namespace rtod
#endif
