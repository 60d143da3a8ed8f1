// rng.cpp - PyRandom (CPython 3.11 random.Random) and CPython numeric helpers.
#include "rng.h"

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "kernel.h"

namespace rtod {
namespace kernel {

namespace {
constexpr int M = 397;
constexpr uint32_t MATRIX_A = 0x9908b0dfU;
constexpr uint32_t UPPER_MASK = 0x80000000U;
constexpr uint32_t LOWER_MASK = 0x7fffffffU;
constexpr double TWOPI = 2.0 * 3.141592653589793;  // random.TWOPI = 2.0 * math.pi

// gauss() calls cos and sin of the same argument: kept in separate functions
// so the compiler cannot merge them into one sincos() call (glibc's sincos is
// not promised to round as cos and sin do).
__attribute__((noinline)) double libm_cos(double x) { return std::cos(x); }
__attribute__((noinline)) double libm_sin(double x) { return std::sin(x); }

int bit_length(uint64_t n) { return n ? 64 - __builtin_clzll(n) : 0; }
}  // namespace

PyRandom::PyRandom(uint64_t s) { seed(s); }

PyRandom::PyRandom(const std::vector<uint32_t>& key) { seed_key(key.data(), key.size()); }

void PyRandom::seed(uint64_t s) {
  uint32_t key[2] = {static_cast<uint32_t>(s), static_cast<uint32_t>(s >> 32)};
  seed_key(key, key[1] ? 2 : 1);
}

void PyRandom::init_genrand(uint32_t s) {
  mt_[0] = s;
  for (int i = 1; i < N; i++) mt_[i] = 1812433253U * (mt_[i - 1] ^ (mt_[i - 1] >> 30)) + static_cast<uint32_t>(i);
  index_ = N;
}

void PyRandom::seed_key(const uint32_t* key, size_t n) {
  // CPython: the key is the seed's words with no leading (high) zero words,
  // at least one word
  while (n > 1 && key[n - 1] == 0) n--;
  static const uint32_t zero = 0;
  if (n == 0) {
    key = &zero;
    n = 1;
  }
  init_genrand(19650218U);
  size_t i = 1, j = 0;
  size_t k = (static_cast<size_t>(N) > n ? static_cast<size_t>(N) : n);
  for (; k; k--) {
    mt_[i] = (mt_[i] ^ ((mt_[i - 1] ^ (mt_[i - 1] >> 30)) * 1664525U)) + key[j] + static_cast<uint32_t>(j);
    i++;
    j++;
    if (i >= static_cast<size_t>(N)) {
      mt_[0] = mt_[N - 1];
      i = 1;
    }
    if (j >= n) j = 0;
  }
  for (k = N - 1; k; k--) {
    mt_[i] = (mt_[i] ^ ((mt_[i - 1] ^ (mt_[i - 1] >> 30)) * 1566083941U)) - static_cast<uint32_t>(i);
    i++;
    if (i >= static_cast<size_t>(N)) {
      mt_[0] = mt_[N - 1];
      i = 1;
    }
  }
  mt_[0] = 0x80000000U;
  gauss_next_.reset();
}

void PyRandom::twist() {
  static const uint32_t mag01[2] = {0x0U, MATRIX_A};
  int kk = 0;
  uint32_t y;
  for (; kk < N - M; kk++) {
    y = (mt_[kk] & UPPER_MASK) | (mt_[kk + 1] & LOWER_MASK);
    mt_[kk] = mt_[kk + M] ^ (y >> 1) ^ mag01[y & 0x1U];
  }
  for (; kk < N - 1; kk++) {
    y = (mt_[kk] & UPPER_MASK) | (mt_[kk + 1] & LOWER_MASK);
    mt_[kk] = mt_[kk + (M - N)] ^ (y >> 1) ^ mag01[y & 0x1U];
  }
  y = (mt_[N - 1] & UPPER_MASK) | (mt_[0] & LOWER_MASK);
  mt_[N - 1] = mt_[M - 1] ^ (y >> 1) ^ mag01[y & 0x1U];
  index_ = 0;
}

uint32_t PyRandom::genrand_uint32() {
  if (index_ >= N) twist();
  uint32_t y = mt_[index_++];
  y ^= (y >> 11);
  y ^= (y << 7) & 0x9d2c5680U;
  y ^= (y << 15) & 0xefc60000U;
  y ^= (y >> 18);
  return y;
}

double PyRandom::random() {
  uint32_t a = genrand_uint32() >> 5;
  uint32_t b = genrand_uint32() >> 6;
  return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0);
}

uint64_t PyRandom::getrandbits(int k) {
  if (k < 0) throw std::invalid_argument("number of bits must be non-negative");
  if (k > 64) throw std::invalid_argument("PyRandom.getrandbits: at most 64 bits");
  if (k == 0) return 0;
  if (k <= 32) return genrand_uint32() >> (32 - k);
  uint64_t lo = genrand_uint32();
  uint64_t hi = genrand_uint32() >> (64 - k);
  return lo | (hi << 32);
}

uint64_t PyRandom::randbelow(uint64_t n) {
  int k = bit_length(n);
  uint64_t r = getrandbits(k);
  while (r >= n && n) r = getrandbits(k);
  return r;
}

int64_t PyRandom::randrange(int64_t stop) {
  if (stop > 0) return static_cast<int64_t>(randbelow(static_cast<uint64_t>(stop)));
  throw std::invalid_argument("empty range for randrange()");
}

int64_t PyRandom::randrange(int64_t start, int64_t stop) {
  if (stop > start) {
    uint64_t width = static_cast<uint64_t>(stop) - static_cast<uint64_t>(start);
    return static_cast<int64_t>(static_cast<uint64_t>(start) + randbelow(width));
  }
  // Python's message names the (exact) width stop - start
  __int128 w = static_cast<__int128>(stop) - static_cast<__int128>(start);
  std::string ws;
  for (__int128 a = -w; a; a /= 10) ws.insert(ws.begin(), static_cast<char>('0' + static_cast<int>(a % 10)));
  ws = w ? "-" + ws : "0";
  throw std::invalid_argument("empty range for randrange() (" + std::to_string(start) + ", " +
                              std::to_string(stop) + ", " + ws + ")");
}

int64_t PyRandom::randint(int64_t a, int64_t b) {
  if (b == INT64_MAX) {
    // randrange(a, b + 1) without overflowing: the width fits in uint64_t
    // unless a = INT64_MIN (width 2**64: beyond this port)
    if (a == INT64_MIN) throw std::invalid_argument("PyRandom.randint: range of 2**64 values not supported");
    uint64_t width = static_cast<uint64_t>(b) - static_cast<uint64_t>(a) + 1;
    return static_cast<int64_t>(static_cast<uint64_t>(a) + randbelow(width));
  }
  return randrange(a, b + 1);
}

double PyRandom::gauss(double mu, double sigma) {
  std::optional<double> z = gauss_next_;
  gauss_next_.reset();
  if (!z) {
    double x2pi = random() * TWOPI;
    double g2rad = std::sqrt(-2.0 * std::log(1.0 - random()));
    z = libm_cos(x2pi) * g2rad;
    gauss_next_ = libm_sin(x2pi) * g2rad;
  }
  return mu + *z * sigma;
}

std::vector<uint32_t> PyRandom::state_words() const {
  std::vector<uint32_t> w(mt_, mt_ + N);
  w.push_back(static_cast<uint32_t>(index_));
  return w;
}

void PyRandom::set_state(const std::vector<uint32_t>& words, std::optional<double> gauss_next) {
  if (words.size() != static_cast<size_t>(N) + 1) throw std::invalid_argument("state vector is the wrong size");
  if (words[N] > static_cast<uint32_t>(N)) throw std::invalid_argument("invalid state");
  std::memcpy(mt_, words.data(), sizeof(mt_));
  index_ = static_cast<int>(words[N]);
  gauss_next_ = gauss_next;
}

// ---------------------------------------------------------------------------
namespace cpy {

double floordiv(double vx, double wx) {
  // Objects/floatobject.c, _float_div_mod (the floor-division half)
  double mod = std::fmod(vx, wx);
  double div = (vx - mod) / wx;
  if (mod) {
    if ((wx < 0) != (mod < 0)) div -= 1.0;
  }
  double floordiv;
  if (div) {
    floordiv = std::floor(div);
    if (div - floordiv > 0.5) floordiv += 1.0;
  } else {
    floordiv = std::copysign(0.0, vx / wx);
  }
  return floordiv;
}

std::string repr(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), x, std::chars_format::scientific);
  std::string s(buf, res.ptr);
  std::string sign;
  if (!s.empty() && s[0] == '-') {
    sign = "-";
    s.erase(0, 1);
  }
  size_t epos = s.find('e');
  int exp10 = std::stoi(s.substr(epos + 1));
  std::string digits;
  for (size_t i = 0; i < epos; i++)
    if (s[i] != '.') digits += s[i];
  int decpt = exp10 + 1;  // value = 0.DIGITS x 10**decpt
  std::string out;
  if (-4 < decpt && decpt <= 16) {
    if (decpt <= 0) {
      out = "0." + std::string(static_cast<size_t>(-decpt), '0') + digits;
    } else if (static_cast<size_t>(decpt) >= digits.size()) {
      out = digits + std::string(static_cast<size_t>(decpt) - digits.size(), '0') + ".0";
    } else {
      out = digits.substr(0, static_cast<size_t>(decpt)) + "." + digits.substr(static_cast<size_t>(decpt));
    }
  } else {
    out = digits.substr(0, 1);
    if (digits.size() > 1) out += "." + digits.substr(1);
    char e[16];
    int ae = exp10 < 0 ? -exp10 : exp10;
    std::snprintf(e, sizeof(e), "e%c%02d", exp10 < 0 ? '-' : '+', ae);
    out += e;
  }
  return sign + out;
}

}  // namespace cpy

// ---------------------------------------------------------------------------
namespace {
namespace pyb = pybind11;

// the 32-bit words of abs(n), least significant first (random_seed's key)
std::vector<uint32_t> seed_words(const pyb::int_& n) {
  pyb::object v = pyb::reinterpret_steal<pyb::object>(PyNumber_Absolute(n.ptr()));
  if (!v) throw pyb::error_already_set();
  std::vector<uint32_t> key;
  pyb::int_ mask(0xFFFFFFFFu), shift(32), zero(0);
  while (v.attr("__gt__")(zero).cast<bool>()) {
    key.push_back(v.attr("__and__")(mask).cast<uint32_t>());
    v = v.attr("__rshift__")(shift);
  }
  return key;
}
// ns per draw, in a C++ loop: random() / gauss() / randbelow(8)
double bench_rng(int64_t calls, const std::string& what) {
  PyRandom r(1);
  double acc = 0.0;
  auto t0 = std::chrono::steady_clock::now();
  if (what == "gauss") {
    for (int64_t c = 0; c < calls; c++) acc += r.gauss(0.0, 1.0);
  } else if (what == "randbelow8") {
    for (int64_t c = 0; c < calls; c++) acc += static_cast<double>(r.randbelow(8));
  } else {
    for (int64_t c = 0; c < calls; c++) acc += r.random();
  }
  auto dt = std::chrono::steady_clock::now() - t0;
  volatile double sink = acc;  // keep the loop
  (void)sink;
  return static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(dt).count()) /
         static_cast<double>(calls > 0 ? calls : 1);
}
}  // namespace

void bind_rng(pybind11::module_& m) {
  namespace pyb = pybind11;
  pyb::class_<PyRandom>(m, "PyRandom", "CPython 3.11 random.Random, bit for bit (the draws the models use).")
      .def(pyb::init([](pyb::int_ seed) { return PyRandom(seed_words(seed)); }), pyb::arg("seed") = 0)
      .def("seed", [](PyRandom& r, pyb::int_ seed) {
        std::vector<uint32_t> key = seed_words(seed);
        r.seed_key(key.data(), key.size());
      })
      .def("random", &PyRandom::random)
      .def("getrandbits", &PyRandom::getrandbits, pyb::arg("k"))
      .def("randbelow", &PyRandom::randbelow, pyb::arg("n"))
      .def("randrange", pyb::overload_cast<int64_t>(&PyRandom::randrange), pyb::arg("stop"))
      .def("randrange", pyb::overload_cast<int64_t, int64_t>(&PyRandom::randrange), pyb::arg("start"),
           pyb::arg("stop"))
      .def("randint", &PyRandom::randint, pyb::arg("a"), pyb::arg("b"))
      .def("gauss", &PyRandom::gauss, pyb::arg("mu") = 0.0, pyb::arg("sigma") = 1.0)
      .def_property_readonly("gauss_next", &PyRandom::gauss_next)
      .def("getstate",
           [](const PyRandom& r) {
             std::vector<uint32_t> w = r.state_words();
             pyb::tuple words(w.size());
             for (size_t i = 0; i < w.size(); i++) words[i] = pyb::int_(w[i]);
             pyb::object g = r.gauss_next() ? pyb::object(pyb::float_(*r.gauss_next())) : pyb::object(pyb::none());
             return pyb::make_tuple(3, words, g);
           })
      .def("setstate", [](PyRandom& r, pyb::tuple st) {
        if (st.size() != 3 || st[0].cast<int>() != 3) throw std::invalid_argument("state with version 3 expected");
        std::vector<uint32_t> w = st[1].cast<std::vector<uint32_t>>();
        std::optional<double> g;
        if (!st[2].is_none()) g = st[2].cast<double>();
        r.set_state(w, g);
      });
  // CPython numeric helpers, bound for the differential tests
  m.def("_bench_rng", &bench_rng, pyb::arg("calls"), pyb::arg("what") = "random");
  m.def("_py_floordiv", &cpy::floordiv);
  m.def("_py_round_int", &cpy::round_int);
  m.def("_py_repr", &cpy::repr);
  m.def("_py_bisect_right", [](const std::vector<double>& a, double x) {
    return cpy::bisect_right(a.data(), a.size(), x);
  });
}

}  // namespace kernel
}  // namespace rtod
