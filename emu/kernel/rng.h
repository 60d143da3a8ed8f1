// rng.h - CPython's random.Random (3.11) bit for bit, and the few CPython
// numeric semantics the kernel's ports need (round(), float //, bisect,
// float repr for error messages).
//
// PyRandom is the Mersenne Twister of Modules/_randommodule.c with the
// Python-level methods of Lib/random.py that the models call: random(),
// getrandbits(), _randbelow() (randbelow), randrange(), randint(), gauss()
// (the cached-pair Box-Muller with gauss_next). Same draws in the same order,
// same doubles: a model's C++ port consumes its generator exactly as its
// Python model consumes random.Random(seed).
#pragma once

#include <stdint.h>

#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace rtod {
namespace kernel {

class PyRandom {
 public:
  static constexpr int N = 624;

  // random.Random(seed) for an int seed >= 0 (a negative Python seed is
  // seeded with its absolute value: pass that). init_by_array over the
  // seed's 32-bit words, least significant first; seed 0 -> key [0].
  explicit PyRandom(uint64_t seed = 0);
  // random.Random(n) for any n >= 0 given as its 32-bit words, least
  // significant first (an empty key = [0]).
  explicit PyRandom(const std::vector<uint32_t>& key);

  void seed(uint64_t seed);                      // Random.seed(seed)
  void seed_key(const uint32_t* key, size_t n);  // Random.seed(n), n as words

  uint32_t genrand_uint32();                     // one Mersenne Twister word
  double random();                               // [0, 1), 53 bits
  // getrandbits(k), 0 <= k <= 64 (k > 32: 32-bit words least significant
  // first, the last one shifted down, as CPython); std::invalid_argument
  // for k < 0 ("number of bits must be non-negative") or k > 64.
  uint64_t getrandbits(int k);
  // _randbelow_with_getrandbits(n): k = n.bit_length(), draw getrandbits(k)
  // until < n. n = 0 draws nothing and returns 0 (as Python: getrandbits(0)).
  uint64_t randbelow(uint64_t n);
  // randrange(stop) / randrange(start, stop) (step 1) and randint(a, b);
  // std::invalid_argument with CPython's message for an empty range.
  int64_t randrange(int64_t stop);
  int64_t randrange(int64_t start, int64_t stop);
  int64_t randint(int64_t a, int64_t b);
  double gauss(double mu = 0.0, double sigma = 1.0);

  // Random.getstate() / setstate(): the 624 words + index, and gauss_next.
  std::vector<uint32_t> state_words() const;     // 625 values (mt..., index)
  int index() const { return index_; }
  std::optional<double> gauss_next() const { return gauss_next_; }
  // std::invalid_argument unless words has 625 values and index <= 624
  void set_state(const std::vector<uint32_t>& words, std::optional<double> gauss_next);

 private:
  void init_genrand(uint32_t s);
  void twist();

  uint32_t mt_[N];
  int index_;
  std::optional<double> gauss_next_;
};

// ---------------------------------------------------------------------------
// CPython numeric semantics (Objects/floatobject.c, Modules/_bisectmodule.c)
namespace cpy {

// int(round(x)) for a finite double: round half to even (nearbyint under the
// default rounding mode). The caller keeps |x| < 2**63.
inline int64_t round_int(double x) { return static_cast<int64_t>(std::nearbyint(x)); }

// x // y for doubles (float_floor_div: fmod, then snap the quotient), y != 0.
double floordiv(double x, double y);

// bisect.bisect_right(a[0:n], x): CPython's loop (same index as Python's even
// on an unsorted list).
inline size_t bisect_right(const double* a, size_t n, double x) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    size_t mid = (lo + hi) / 2;
    if (x < a[mid])
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}

// repr(x) of a Python float (shortest round trip, Python's layout: 1.0,
// 1e-05, 1e+16, inf, nan), for error messages that match the models'.
std::string repr(double x);

}  // namespace cpy

}  // namespace kernel
}  // namespace rtod
