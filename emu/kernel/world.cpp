// world.cpp - exact port of emu/rtod_emu/models/world.py (see world.h).
//
// Every expression keeps the Python model's operations and their order
// (a + b + c is (a + b) + c, -a * b is (-a) * b, int * float converts the
// int first); Python's min(a, b) is "b if b < a else a" and max(a, b) "b if
// b > a else a" (that matters for NaN and signed zeros). The only liberties
// are ones that cannot change a bit: a ray's cos/sin computed once for all
// boxes instead of once per box, and its acos only for the nearest hit.
#include "world.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

namespace rtod {
namespace kernel {

namespace {

constexpr double kEps = 1e-12;                     // world.py _EPS
constexpr double kPi = 3.141592653589793;          // Py_MATH_PI
const double kDegToRad = kPi / 180.0;              // mathmodule.c degToRad
const double kRadToDeg = 180.0 / kPi;              // mathmodule.c radToDeg

// math.sin / math.cos: libm's sin and cos, each on its own. GCC turns a
// sin(x) and a cos(x) of the same x into one sincos(x) call; glibc's gives
// the same bits, but CPython calls the two, so the port does too: sin's
// argument goes through an empty asm the optimiser cannot see through.
inline double opaque(double x) {
#if defined(__x86_64__) || defined(__i386__)
  __asm__("" : "+x"(x));
#elif defined(__aarch64__)
  __asm__("" : "+w"(x));
#else
  volatile double v = x;
  x = v;
#endif
  return x;
}
inline double py_sin(double x) { return std::sin(opaque(x)); }
inline double py_cos(double x) { return std::cos(x); }

inline double py_min(double a, double b) { return b < a ? b : a; }
inline double py_max(double a, double b) { return b > a ? b : a; }

inline uint64_t bits_of(double x) {
  uint64_t u;
  memcpy(&u, &x, sizeof u);
  return u;
}
inline double from_bits(uint64_t u) {
  double x;
  memcpy(&x, &u, sizeof x);
  return x;
}

// frexp(x)'s exponent for a finite x > 0
inline int frexp_exp(double x) {
  int e = int((bits_of(x) >> 52) & 0x7ff);
  if (e == 0) {
    std::frexp(x, &e);
    return e;
  }
  return e - 1022;
}
// ldexp(1.0, k)
inline double pow2(int k) {
  if (k >= -1022 && k <= 1023) return from_bits(uint64_t(k + 1023) << 52);
  return std::ldexp(1.0, k);
}

// Python's true division of two ints (correctly rounded, as long_true_divide)
double py_int_div(int64_t a, int64_t b) {
  const int64_t lim = int64_t(1) << 53;
  if (a >= -lim && a <= lim && b >= -lim && b <= lim) return double(a) / double(b);
  bool neg = (a < 0) != (b < 0);
  unsigned __int128 ua = a < 0 ? (unsigned __int128)(-(__int128)a) : (unsigned __int128)a;
  unsigned __int128 ub = b < 0 ? (unsigned __int128)(-(__int128)b) : (unsigned __int128)b;
  if (ua == 0) return neg ? -0.0 : 0.0;
  // scale so the integer quotient has >= 55 bits, fold the remainder into
  // its lowest bit (sticky), convert once (round-half-even), rescale (exact)
  auto bitlen = [](unsigned __int128 v) { int n = 0; while (v) { v >>= 1; ++n; } return n; };
  int k = bitlen(ub) + 55 - bitlen(ua);
  if (k < 0) k = 0;
  ua <<= k;
  unsigned __int128 q = ua / ub, r = ua % ub;
  uint64_t q64 = uint64_t(q) | (r != 0 ? 1u : 0u);
  double d = std::ldexp(double(q64), -k);
  return neg ? -d : d;
}

// ------------------------------------------------------- Python's reprs
std::string py_repr_float(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::scientific);
  std::string s(buf, res.ptr);
  bool neg = s[0] == '-';
  if (neg) s.erase(0, 1);
  size_t epos = s.find('e');
  int exp10 = atoi(s.c_str() + epos + 1);
  std::string digits;
  for (size_t i = 0; i < epos; ++i)
    if (s[i] != '.') digits += s[i];
  int decpt = exp10 + 1;
  std::string out;
  if (decpt > -4 && decpt <= 16) {
    int nd = int(digits.size());
    if (decpt <= 0)
      out = "0." + std::string(size_t(-decpt), '0') + digits;
    else if (decpt >= nd)
      out = digits + std::string(size_t(decpt - nd), '0') + ".0";
    else
      out = digits.substr(0, size_t(decpt)) + "." + digits.substr(size_t(decpt));
  } else {
    out = digits.substr(0, 1);
    if (digits.size() > 1) out += "." + digits.substr(1);
    char eb[16];
    snprintf(eb, sizeof eb, "e%c%02d", decpt - 1 < 0 ? '-' : '+', std::abs(decpt - 1));
    out += eb;
  }
  return neg ? "-" + out : out;
}

std::string py_repr_str(const std::string& s) {
  bool sq = s.find('\'') != std::string::npos, dq = s.find('"') != std::string::npos;
  char quote = (sq && !dq) ? '"' : '\'';
  std::string out(1, quote);
  for (unsigned char c : s) {
    if (c == quote || c == '\\') {
      out += '\\';
      out += char(c);
    } else if (c == '\t') {
      out += "\\t";
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c < 0x20 || c == 0x7f) {
      char b[8];
      snprintf(b, sizeof b, "\\x%02x", c);
      out += b;
    } else {
      out += char(c);
    }
  }
  out += quote;
  return out;
}

// _util.check_nonneg / check_pos (floats) and check_nonneg(integer=True)
double check_nonneg(const char* name, double v) {
  if (!std::isfinite(v) || v < 0)
    throw std::invalid_argument(std::string(name) + " must be a finite number >= 0, got " + py_repr_float(v));
  return v;
}
double check_pos(const char* name, double v) {
  check_nonneg(name, v);
  if (v <= 0) throw std::invalid_argument(std::string(name) + " must be > 0, got " + py_repr_float(v));
  return v;
}
int64_t check_nonneg_int(const char* name, int64_t v) {
  if (v < 0) throw std::invalid_argument(std::string(name) + " must be >= 0, got " + std::to_string(v));
  return v;
}

}  // namespace

double py_radians(double deg) { return deg * kDegToRad; }
double py_degrees(double rad) { return rad * kRadToDeg; }

double py_hypot(double x, double y) {
  // math_hypot: fabs, max (strict >, from 0.0), NaN flag; then vector_norm
  const double T27 = 134217729.0;   // 2**27 + 1 (Veltkamp split)
  double vec[2] = {std::fabs(x), std::fabs(y)};
  double max = 0.0;
  bool found_nan = false;
  for (double v : vec) {
    found_nan |= std::isnan(v);
    if (v > max) max = v;
  }
  if (std::isinf(max)) return max;
  if (found_nan) return NAN;
  if (max == 0.0) return max;
  int max_e = frexp_exp(max);
  double csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0, oldcsum, t, hi, lo, h, v;
  if (max_e >= -1023) {
    double scale = pow2(-max_e);
    for (int i = 0; i < 2; ++i) {
      v = vec[i];
      v *= scale;
      t = v * T27;
      hi = t - (t - v);
      lo = v - hi;
      v = hi * hi;
      oldcsum = csum;
      csum += v;
      frac1 += (oldcsum - csum) + v;
      v = 2.0 * hi * lo;
      oldcsum = csum;
      csum += v;
      frac2 += (oldcsum - csum) + v;
      frac3 += lo * lo;
    }
    h = std::sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    v = h;
    t = v * T27;
    hi = t - (t - v);
    lo = v - hi;
    v = -hi * hi;
    oldcsum = csum;
    csum += v;
    frac1 += (oldcsum - csum) + v;
    v = -2.0 * hi * lo;
    oldcsum = csum;
    csum += v;
    frac2 += (oldcsum - csum) + v;
    v = -lo * lo;
    oldcsum = csum;
    csum += v;
    frac3 += (oldcsum - csum) + v;
    v = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + v / (2.0 * h)) / scale;
  }
  // tiny maximum (subnormal range): 3.11 divides by the maximum
  for (int i = 0; i < 2; ++i) {
    v = vec[i] / max;
    v = v * v;
    oldcsum = csum;
    csum += v;
    frac1 += (oldcsum - csum) + v;
  }
  return max * std::sqrt(csum - 1.0 + frac1);
}

// ------------------------------------------------------------------ Box
Box::Box(double cx, double cy, double w, double h, double angle_deg, std::string name)
    : cx_(cx), cy_(cy), w_(w), h_(h), angle_deg_(angle_deg), name_(std::move(name)) {
  const char* keys[3] = {"cx", "cy", "angle_deg"};
  const double vals[3] = {cx, cy, angle_deg};
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(vals[i]))
      throw std::invalid_argument("Box " + py_repr_str(name_) + ": " + keys[i] + " must be finite");
  if (!(w > 0 && h > 0 && std::isfinite(w) && std::isfinite(h)))
    throw std::invalid_argument("Box " + py_repr_str(name_) + ": width and height must be > 0, got w=" +
                                py_repr_float(w) + ", h=" + py_repr_float(h));
  double a = py_radians(angle_deg);
  c_ = py_cos(a);
  s_ = py_sin(a);
  hx_ = w_ / 2;
  hy_ = h_ / 2;
}

std::pair<double, double> Box::to_local(double x, double y) const {
  double dx = x - cx_, dy = y - cy_;
  return {dx * c_ + dy * s_, -dx * s_ + dy * c_};
}

std::array<std::pair<double, double>, 4> Box::corners() const {
  double hx = w_ / 2, hy = h_ / 2;
  const double l[4][2] = {{-hx, -hy}, {hx, -hy}, {hx, hy}, {-hx, hy}};
  std::array<std::pair<double, double>, 4> out;
  for (int i = 0; i < 4; ++i) {
    double lx = l[i][0], ly = l[i][1];
    out[size_t(i)] = {cx_ + lx * c_ - ly * s_, cy_ + lx * s_ + ly * c_};
  }
  return out;
}

double Box::signed_distance(double x, double y) const {
  double dx = x - cx_, dy = y - cy_;
  double lx = dx * c_ + dy * s_, ly = -dx * s_ + dy * c_;
  double qx = std::fabs(lx) - hx_, qy = std::fabs(ly) - hy_;
  if (qx <= 0 && qy <= 0) return py_max(qx, qy);
  return py_hypot(py_max(qx, 0.0), py_max(qy, 0.0));
}

// One slab of Box.raycast's test (o, d, half: one axis in box coordinates).
// 0: no hit, whatever the other axis says; 1: go on; 2: go on, this slab
// gave t_near (its face is the one hit so far). Besides Python's parallel
// case it returns 0 for a ray outside the slab moving away from it: t1, t2
// < 0, so t_far < 0 in the end (fewer divisions, same result).
static inline int slab(double o, double d, double half, double& t_near, double& t_far) {
  if (std::fabs(d) < kEps) return std::fabs(o) > half ? 0 : 1;
  if (d > 0 ? o > half : o < -half) return 0;
  double t1 = (-half - o) / d, t2 = (half - o) / d;
  if (t1 > t2) std::swap(t1, t2);
  int entered = 1;
  if (t1 > t_near) {
    t_near = t1;
    entered = 2;
  }
  t_far = py_min(t_far, t2);
  return entered;
}

bool Box::ray_hit_local(double lox, double loy, double dxw, double dyw, double max_range, const double* nearer,
                        double* distance, double* cos_inc) const {
  const double ldx = dxw * c_ + dyw * s_;
  const double ldy = -dxw * s_ + dyw * c_;
  double t_near = -INFINITY, t_far = INFINITY, lnx = 0.0, lny = 0.0;
  bool have_normal = false;
  int a = slab(lox, ldx, hx_, t_near, t_far);   // axis 0
  if (a == 0) return false;
  if (a == 2) {
    have_normal = true;
    lnx = ldx > 0 ? -1.0 : 1.0;   // the face hit first faces against the ray
    lny = 0.0;
  }
  // t_near only grows and t_far only shrinks: these outcomes stand (NaNs
  // fail the comparisons and go on)
  if (t_far < 0 || t_near > max_range || (nearer && t_near >= *nearer)) return false;
  a = slab(loy, ldy, hy_, t_near, t_far);       // axis 1
  if (a == 0) return false;
  if (a == 2) {
    have_normal = true;
    lnx = 0.0;
    lny = ldy > 0 ? -1.0 : 1.0;
  }
  if (t_near > t_far || t_far < 0 || t_near < 0 || !have_normal) return false;
  *distance = t_near;
  *cos_inc = std::fabs(ldx * lnx + ldy * lny);
  return true;
}

bool Box::ray_hit(double ox, double oy, double dxw, double dyw, double* distance, double* cos_inc) const {
  std::pair<double, double> lo = to_local(ox, oy);
  return ray_hit_local(lo.first, lo.second, dxw, dyw, INFINITY, nullptr, distance, cos_inc);
}

static inline double incidence_deg(double cos_inc) { return py_degrees(std::acos(py_min(1.0, cos_inc))); }

std::optional<std::pair<double, double>> Box::raycast(double ox, double oy, double angle_rad) const {
  double d, ci;
  if (!ray_hit(ox, oy, py_cos(angle_rad), py_sin(angle_rad), &d, &ci)) return std::nullopt;
  return std::make_pair(d, incidence_deg(ci));
}

// ---------------------------------------------------------------- Arena
Arena::Arena(std::vector<Box> boxes) : boxes_(std::move(boxes)) {}

const Box& Arena::add(Box box) {
  boxes_.push_back(std::move(box));
  return boxes_.back();
}

Arena Arena::walled(double width, double height, double thickness, double ox, double oy,
                    const std::vector<Box>& boxes) {
  double W = check_pos("width", width), H = check_pos("height", height), T = check_pos("thickness", thickness);
  std::vector<Box> all;
  all.reserve(4 + boxes.size());
  all.emplace_back(ox + W / 2, oy - T / 2, W + 2 * T, T, 0.0, "wall_south");
  all.emplace_back(ox + W / 2, oy + H + T / 2, W + 2 * T, T, 0.0, "wall_north");
  all.emplace_back(ox - T / 2, oy + H / 2, T, H, 0.0, "wall_west");
  all.emplace_back(ox + W + T / 2, oy + H / 2, T, H, 0.0, "wall_east");
  all.insert(all.end(), boxes.begin(), boxes.end());
  return Arena(std::move(all));
}

std::optional<RayHit> Arena::raycast(double ox, double oy, double angle_rad, double max_range) const {
  constexpr size_t kStack = 64;
  if (boxes_.size() > kStack) {   // (no arena this large is shipped)
    std::vector<double> local(2 * boxes_.size());
    local_origins(ox, oy, local.data());
    return raycast_local(local.data(), angle_rad, max_range);
  }
  double local[2 * kStack];
  local_origins(ox, oy, local);
  return raycast_local(local, angle_rad, max_range);
}

void Arena::local_origins(double ox, double oy, double* local_xy) const {
  const size_t n = boxes_.size();
  for (size_t i = 0; i < n; ++i) {
    std::pair<double, double> lo = boxes_[i].to_local(ox, oy);
    local_xy[2 * i] = lo.first;
    local_xy[2 * i + 1] = lo.second;
  }
}

std::optional<RayHit> Arena::raycast_local(const double* local_xy, double angle_rad, double max_range) const {
  // Box.raycast computes the direction per box: the same two values
  const double dxw = py_cos(angle_rad), dyw = py_sin(angle_rad);
  int best = -1;
  double best_d = 0.0, best_ci = 0.0;
  const size_t n = boxes_.size();
  for (size_t i = 0; i < n; ++i) {
    double d, ci;
    // Arena.raycast's condition; the box gives up early when it cannot meet it
    if (boxes_[i].ray_hit_local(local_xy[2 * i], local_xy[2 * i + 1], dxw, dyw, max_range,
                                best < 0 ? nullptr : &best_d, &d, &ci) &&
        d <= max_range && (best < 0 || d < best_d)) {
      best = int(i);
      best_d = d;
      best_ci = ci;
    }
  }
  if (best < 0) return std::nullopt;
  return RayHit{best_d, incidence_deg(best_ci), best, &boxes_[size_t(best)]};
}

Clearance Arena::clearance(double x, double y, double radius) const {
  double best = INFINITY;
  const Box* which = nullptr;
  for (const Box& b : boxes_) {
    double g = b.signed_distance(x, y) - radius;
    if (g < best) {
      best = g;
      which = &b;
    }
  }
  return Clearance{best, which};
}

const Box* Arena::overlapping(double x, double y, double radius) const {
  for (const Box& b : boxes_)
    if (b.signed_distance(x, y) < radius) return &b;
  return nullptr;
}

// ------------------------------------------------------------ DiffDrive
DiffDrive::DiffDrive(const Arena* arena, double x, double y, double heading, const DiffDriveParams& params)
    : arena_(arena ? arena : &own_arena_), p_(params) {
  p_.wheel_base_m = check_pos("wheel_base_m", params.wheel_base_m);
  p_.max_wheel_speed_mps = check_nonneg("max_wheel_speed_mps", params.max_wheel_speed_mps);
  p_.radius_m = check_nonneg("radius_m", params.radius_m);
  p_.max_substep_ns = check_nonneg_int("max_substep_ns", params.max_substep_ns);
  if (p_.max_substep_ns == 0) throw std::invalid_argument("max_substep_ns must be > 0");
  p_.release_m = check_nonneg("release_m", params.release_m);
  p_.history_ns = check_nonneg_int("history_ns", params.history_ns);
  const Box* b = arena_->overlapping(x, y, p_.radius_m);
  if (b)
    throw std::invalid_argument("initial pose (" + py_repr_float(x) + ", " + py_repr_float(y) +
                                ") overlaps box " + py_repr_str(b->name()));
  st_.t = params.t0_ns;
  st_.x = x;
  st_.y = y;
  st_.h = heading;
  hist_.reserve(512);
  hist_.push_back(Sample{st_.t, x, y, heading});
}

std::pair<double, double> DiffDrive::wheel_speeds(const DriveState& st) const {
  const WorldMotorPins& p = p_.pins;
  double m = p_.max_wheel_speed_mps / 255.0;
  double vl = m * double(st.lpwm) * (st.ldir == p.left_forward_level ? 1.0 : -1.0);
  double vr = m * double(st.rpwm) * (st.rdir == p.right_forward_level ? 1.0 : -1.0);
  return {vl, vr};
}

void DiffDrive::on_pin_event(int64_t t, int pin, int kind, int64_t value) {
  if (t < st_.t) {
    ++late_events_;
    t = st_.t;
  }
  // bisect.insort by (t, order): order only grows, so after every t' <= t
  auto it = std::upper_bound(pending_.begin(), pending_.end(), t,
                             [](int64_t tv, const Queued& q) { return tv < q.t; });
  pending_.insert(it, Queued{t, order_, pin, kind, value});
  ++order_;
}

void DiffDrive::on_pin_events(const PinEvent* events, size_t n) {
  for (size_t i = 0; i < n; ++i) on_pin_event(events[i].t, events[i].pin, events[i].kind, events[i].value);
}

void DiffDrive::advance(int64_t t_ns) {
  if (t_ns < st_.t)
    throw std::invalid_argument("advance(" + std::to_string(t_ns) + ") is before the robot's time " +
                                std::to_string(st_.t));
  size_t n = run_(st_, t_ns, true);
  pending_.erase(pending_.begin(), pending_.begin() + ptrdiff_t(n));
  // trim history (keep at least one sample before the window)
  int64_t lim = st_.t - p_.history_ns;
  while (hist_.size() - hist_head_ > 2 && hist_[hist_head_ + 1].t <= lim) ++hist_head_;
  if (hist_head_ >= 256 && hist_head_ * 2 >= hist_.size()) {
    hist_.erase(hist_.begin(), hist_.begin() + ptrdiff_t(hist_head_));
    hist_head_ = 0;
  }
}

Pose DiffDrive::pose_at(int64_t t_ns) const {
  if (t_ns == st_.t) return pose();
  if (t_ns > st_.t) {
    DriveState tmp = st_;
    run_(tmp, t_ns, false);
    return Pose{tmp.x, tmp.y, tmp.h};
  }
  const Sample* h = hist_.data() + hist_head_;
  const size_t n = hist_.size() - hist_head_;
  if (t_ns < h[0].t)
    throw std::invalid_argument("pose_at(" + std::to_string(t_ns) + "): older than the kept history (from " +
                                std::to_string(h[0].t) + " ns)");
  // bisect_right(times, t_ns) - 1
  size_t i = size_t(std::upper_bound(h, h + n, t_ns, [](int64_t tv, const Sample& s) { return tv < s.t; }) - h) - 1;
  const Sample& a = h[i];
  if (i + 1 >= n) return Pose{a.x, a.y, a.h};
  const Sample& b = h[i + 1];
  double f = b.t > a.t ? py_int_div(t_ns - a.t, b.t - a.t) : 0.0;
  return Pose{a.x + (b.x - a.x) * f, a.y + (b.y - a.y) * f, a.h + (b.h - a.h) * f};
}

Pose DiffDrive::sensor_at(int64_t t_ns) const {
  Pose p = pose_at(t_ns);
  return Pose{p.x + p_.sensor_offset_m * py_cos(p.heading), p.y + p_.sensor_offset_m * py_sin(p.heading),
              p.heading};
}

void DiffDrive::apply_(DriveState& st, int pin, int kind, int64_t value) const {
  const WorldMotorPins& p = p_.pins;
  if (kind == 2) return;
  if (pin == p.left_dir || pin == p.right_dir) {
    int level = kind == 0 ? (value ? 1 : 0) : (value >= 128 ? 1 : 0);
    if (pin == p.left_dir)
      st.ldir = level;
    else
      st.rdir = level;
  }
  if (pin == p.left_pwm || pin == p.right_pwm) {
    int duty = kind == 0 ? (value ? 255 : 0) : int(std::max<int64_t>(0, std::min<int64_t>(255, value)));
    if (pin == p.left_pwm)
      st.lpwm = duty;
    else
      st.rpwm = duty;
  }
}

size_t DiffDrive::run_(DriveState& st, int64_t t_target, bool commit) const {
  size_t i = 0;
  const size_t n = pending_.size();
  const Queued* ev = pending_.data();
  for (;;) {
    while (i < n && ev[i].t <= st.t) {
      apply_(st, ev[i].pin, ev[i].kind, ev[i].value);
      ++i;
    }
    if (st.t >= t_target) break;
    int64_t t_next = i < n ? (ev[i].t < t_target ? ev[i].t : t_target) : t_target;
    move_(st, t_next, commit);
  }
  return i;
}

void DiffDrive::integrate(double x, double y, double h, double v, double w, double dt, double* nx, double* ny,
                          double* nh) {
  if (std::fabs(w) < 1e-12) {
    *nx = x + v * dt * py_cos(h);
    *ny = y + v * dt * py_sin(h);
    *nh = h;
    return;
  }
  double h1 = h + w * dt;
  double r = v / w;
  *nx = x + r * (py_sin(h1) - py_sin(h));
  *ny = y - r * (py_cos(h1) - py_cos(h));
  *nh = h1;
}

void DiffDrive::record_sample_(int64_t t, double x, double y, double h) const {
  hist_.push_back(Sample{t, x, y, h});
}

void DiffDrive::move_(DriveState& st, int64_t t_end, bool commit) const {
  std::pair<double, double> vlr = wheel_speeds(st);
  const double vl = vlr.first, vr = vlr.second;
  const double v = (vl + vr) / 2.0, w = (vr - vl) / p_.wheel_base_m;
  const Arena& arena = *arena_;
  const double r = p_.radius_m;
  if (v == 0.0 && w == 0.0) {
    st.t = t_end;
    if (commit) record_sample_(st.t, st.x, st.y, st.h);
    return;
  }
  // free room around the footprint: no overlap test while the distance
  // moved stays below it (world.py's comment)
  double room = st.contact ? -1.0 : arena.clearance(st.x, st.y, r).gap;
  const double speed = std::fabs(v);
  while (st.t < t_end) {
    int64_t rest = t_end - st.t;
    int64_t dt_ns = rest < p_.max_substep_ns ? rest : p_.max_substep_ns;
    double dt = double(dt_ns) * 1e-9;
    double nx, ny, nh;
    integrate(st.x, st.y, st.h, v, w, dt, &nx, &ny, &nh);
    double step = speed * dt;
    st.travel_l += std::fabs(vl) * dt;
    st.travel_r += std::fabs(vr) * dt;
    const Box* hit;
    if (room > step) {
      room -= step;
      hit = nullptr;
    } else {
      hit = arena.overlapping(nx, ny, r);
      if (hit == nullptr && !st.contact) room = arena.clearance(nx, ny, r).gap;
    }
    if (hit == nullptr) {
      st.x = nx;
      st.y = ny;
      st.h = nh;
      if (st.contact && arena.clearance(nx, ny, r).gap > p_.release_m) st.contact = false;
    } else if (st.contact) {
      st.h = nh;   // blocked: turn on the spot only
    } else {
      double lo = 0.0, hi = 1.0;   // bisect the free fraction of the sub-step
      for (int k = 0; k < 30; ++k) {
        double mid = (lo + hi) / 2;
        double mx, my, mh;
        integrate(st.x, st.y, st.h, v, w, dt * mid, &mx, &my, &mh);
        if (arena.overlapping(mx, my, r) == nullptr)
          lo = mid;
        else
          hi = mid;
      }
      double fx, fy, fh;
      integrate(st.x, st.y, st.h, v, w, dt * lo, &fx, &fy, &fh);
      int64_t tc = st.t + int64_t(std::nearbyint(double(dt_ns) * lo));
      if (commit) {
        record_sample_(tc, fx, fy, st.h + w * dt * lo);
        collisions_.push_back(Collision{tc, fx, fy, hit->name(), arena.index_of(hit)});
      }
      st.x = fx;
      st.y = fy;
      st.h = nh;
      st.contact = true;
    }
    st.t += dt_ns;
    if (commit) record_sample_(st.t, st.x, st.y, st.h);
  }
}

// ------------------------------------------------------ SonarArenaSource
SonarArenaSource::SonarArenaSource(const Arena& arena, const DiffDrive& robot, double cone_half_deg, int rays,
                                   double max_incidence_deg, double max_range_m)
    : arena_(arena), robot_(robot) {
  cone_half_deg_ = check_nonneg("cone_half_deg", cone_half_deg);
  if (cone_half_deg_ >= 90) throw std::invalid_argument("cone_half_deg must be < 90");
  if (rays < 1) throw std::invalid_argument("rays must be an int >= 1, got " + std::to_string(rays));
  rays_ = rays;
  max_incidence_deg_ = check_nonneg("max_incidence_deg", max_incidence_deg);
  if (max_incidence_deg_ > 90) throw std::invalid_argument("max_incidence_deg must be <= 90");
  max_range_m_ = check_pos("max_range_m", max_range_m);
  if (rays == 1) {
    offsets_.push_back(0.0);
  } else {
    double c = py_radians(cone_half_deg_);
    for (int k = 0; k < rays; ++k) offsets_.push_back(-c + 2 * c * double(k) / double(rays - 1));
  }
}

std::optional<Echo> SonarArenaSource::echo_from(double x, double y, double heading) const {
  // every ray starts at (x, y): its coordinates in each box once for all
  constexpr size_t kStack = 64;
  double local[2 * kStack];
  const bool shared = arena_.boxes().size() <= kStack;
  if (shared) arena_.local_origins(x, y, local);
  std::optional<Echo> best;
  for (double off : offsets_) {
    std::optional<RayHit> hit = shared ? arena_.raycast_local(local, heading + off, max_range_m_)
                                       : arena_.raycast(x, y, heading + off, max_range_m_);
    if (!hit || hit->incidence_deg >= max_incidence_deg_) continue;
    if (!best || hit->distance < best->distance_m) best = Echo{hit->distance, hit->incidence_deg};
  }
  return best;
}

void SonarArenaSource::set_mount(double x, double y, double heading) {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(heading))
    throw std::invalid_argument("sensor mount must be finite");
  has_mount_ = true;
  mount_x_ = x;
  mount_y_ = y;
  mount_h_ = heading;
}

Pose SonarArenaSource::pose_at(int64_t t_ns) const {
  if (!has_mount_) return robot_.sensor_at(t_ns);
  Pose p = robot_.pose_at(t_ns);
  if (mount_y_ == 0.0 && mount_h_ == 0.0)   // DiffDrive::sensor_at's operations, in its order
    return Pose{p.x + mount_x_ * py_cos(p.heading), p.y + mount_x_ * py_sin(p.heading), p.heading};
  const double c = py_cos(p.heading), s = py_sin(p.heading);
  return Pose{p.x + mount_x_ * c - mount_y_ * s, p.y + mount_x_ * s + mount_y_ * c, p.heading + mount_h_};
}

std::optional<Echo> SonarArenaSource::at(int64_t t_ns) {
  Pose s = pose_at(t_ns);
  return echo_from(s.x, s.y, s.heading);
}

// ------------------------------------------------------------- bindings
// For the differential tests (emu/tests/test_kernel_world.py); the
// scheduler uses the C++ classes directly. Boxes are returned as indices
// into the arena's box list, poses as (x, y, heading) tuples, echoes as the
// Echo bound by hcsr04.cpp.
namespace py = pybind11;
using namespace pybind11::literals;

static py::tuple pose_obj(const Pose& p) { return py::make_tuple(p.x, p.y, p.heading); }

void bind_world(py::module_& m) {
  m.def("world_hypot", &py_hypot, "CPython 3.11 math.hypot(x, y), as the world port computes it");
  m.def("_world_int_div", &py_int_div, "Python's int / int (correctly rounded), as pose_at interpolates");

  py::class_<Box>(m, "Box")
      .def(py::init<double, double, double, double, double, std::string>(), "cx"_a, "cy"_a, "w"_a, "h"_a,
           "angle_deg"_a = 0.0, "name"_a = "")
      .def_property_readonly("cx", &Box::cx)
      .def_property_readonly("cy", &Box::cy)
      .def_property_readonly("w", &Box::w)
      .def_property_readonly("h", &Box::h)
      .def_property_readonly("angle_deg", &Box::angle_deg)
      .def_property_readonly("name", &Box::name)
      .def("to_local", &Box::to_local)
      .def("corners",
           [](const Box& b) {
             auto c = b.corners();
             return std::vector<std::pair<double, double>>(c.begin(), c.end());
           })
      .def("signed_distance", &Box::signed_distance)
      .def("raycast", &Box::raycast, "ox"_a, "oy"_a, "angle_rad"_a);

  py::class_<Arena>(m, "Arena")
      .def(py::init<std::vector<Box>>(), "boxes"_a = std::vector<Box>{})
      .def("add", [](Arena& a, const Box& b) { return a.add(b); })
      .def_property_readonly("boxes", [](const Arena& a) { return a.boxes(); })
      .def_static(
          "walled",
          [](double width, double height, double thickness, std::pair<double, double> origin,
             const std::vector<Box>& boxes) {
            return Arena::walled(width, height, thickness, origin.first, origin.second, boxes);
          },
          "width"_a, "height"_a, "thickness"_a = 0.05, "origin"_a = std::make_pair(0.0, 0.0),
          "boxes"_a = std::vector<Box>{})
      .def(
          "raycast",
          [](const Arena& a, std::pair<double, double> o, double angle, double max_range) -> py::object {
            auto h = a.raycast(o.first, o.second, angle, max_range);
            if (!h) return py::none();
            return py::make_tuple(h->distance, h->incidence_deg, h->box_index);
          },
          "origin_xy"_a, "angle_rad"_a, "max_range"_a = INFINITY)
      .def(
          "clearance",
          [](const Arena& a, double x, double y, double radius) {
            Clearance c = a.clearance(x, y, radius);
            return py::make_tuple(c.gap, c.box ? py::object(py::int_(a.index_of(c.box))) : py::none());
          },
          "x"_a, "y"_a, "radius"_a)
      .def(
          "overlapping",
          [](const Arena& a, double x, double y, double radius) -> py::object {
            const Box* b = a.overlapping(x, y, radius);
            return b ? py::object(py::int_(a.index_of(b))) : py::none();
          },
          "x"_a, "y"_a, "radius"_a);

  py::class_<DiffDrive>(m, "DiffDrive")
      .def(py::init([](const Arena* arena, std::tuple<double, double, double> pose, double wheel_base_m,
                       double max_wheel_speed_mps, double radius_m, double sensor_offset_m,
                       const WorldMotorPins& pins, int64_t max_substep_ns, double release_m, int64_t history_ns,
                       int64_t t0_ns) {
             DiffDriveParams p;
             p.wheel_base_m = wheel_base_m;
             p.max_wheel_speed_mps = max_wheel_speed_mps;
             p.radius_m = radius_m;
             p.sensor_offset_m = sensor_offset_m;
             p.pins = pins;
             p.max_substep_ns = max_substep_ns;
             p.release_m = release_m;
             p.history_ns = history_ns;
             p.t0_ns = t0_ns;
             return new DiffDrive(arena, std::get<0>(pose), std::get<1>(pose), std::get<2>(pose), p);
           }),
           "arena"_a = nullptr, "pose"_a = std::make_tuple(0.0, 0.0, 0.0), "wheel_base_m"_a = 0.15,
           "max_wheel_speed_mps"_a = 0.5, "radius_m"_a = 0.09, "sensor_offset_m"_a = 0.08,
           "pins"_a = WorldMotorPins{}, "max_substep_ns"_a = 5000000, "release_m"_a = 0.001,
           "history_ns"_a = 1000000000, "t0_ns"_a = 0, py::keep_alive<1, 2>())
      .def_property_readonly("t_ns", &DiffDrive::t_ns)
      .def_property_readonly("pose", [](const DiffDrive& d) { return pose_obj(d.pose()); })
      .def_property_readonly("in_contact", &DiffDrive::in_contact)
      .def_property_readonly("late_events", &DiffDrive::late_events)
      .def_property_readonly("pending_events", &DiffDrive::pending_events)
      .def("wheel_speeds", [](const DiffDrive& d) { return d.wheel_speeds(); })
      .def_property_readonly("wheel_travel", &DiffDrive::wheel_travel,
                             "(left, right) distance each wheel has rolled (m), slipping included")
      .def_property_readonly("state",
                             [](const DiffDrive& d) {
                               const DriveState& s = d.state();
                               return py::dict("t"_a = s.t, "x"_a = s.x, "y"_a = s.y, "h"_a = s.h,
                                               "ldir"_a = s.ldir, "lpwm"_a = s.lpwm, "rdir"_a = s.rdir,
                                               "rpwm"_a = s.rpwm, "contact"_a = s.contact);
                             })
      .def("on_pin_events",
           [](DiffDrive& d, const std::vector<std::tuple<int64_t, int, int, int64_t>>& evs) {
             for (const auto& e : evs) d.on_pin_event(std::get<0>(e), std::get<1>(e), std::get<2>(e), std::get<3>(e));
           })
      .def("advance", &DiffDrive::advance, "t_ns"_a)
      .def("pose_at", [](const DiffDrive& d, int64_t t) { return pose_obj(d.pose_at(t)); }, "t_ns"_a)
      .def("sensor_at", [](const DiffDrive& d, int64_t t) { return pose_obj(d.sensor_at(t)); }, "t_ns"_a)
      .def_property_readonly("collisions",
                             [](const DiffDrive& d) {
                               py::list out;
                               for (const Collision& c : d.collisions())
                                 out.append(py::make_tuple(c.t_ns, c.x, c.y, c.box));
                               return out;
                             })
      .def_property_readonly("collision_boxes",
                             [](const DiffDrive& d) {
                               py::list out;
                               for (const Collision& c : d.collisions()) out.append(c.box_index);
                               return out;
                             })
      .def_property_readonly("history",
                             [](const DiffDrive& d) {
                               py::list out;
                               for (size_t i = 0; i < d.history_size(); ++i) {
                                 const DiffDrive::Sample& s = d.history(i);
                                 out.append(py::make_tuple(s.t, s.x, s.y, s.h));
                               }
                               return out;
                             })
      .def_property_readonly("history_size", &DiffDrive::history_size)
      .def(
          "history_at",
          [](const DiffDrive& d, size_t i) {
            if (i >= d.history_size()) throw py::index_error("history index out of range");
            const DiffDrive::Sample& s = d.history(i);
            return py::make_tuple(s.t, s.x, s.y, s.h);
          },
          "i"_a)
      .def(
          "history_since",
          [](const DiffDrive& d, size_t start) {
            py::list out;
            for (size_t i = start; i < d.history_size(); ++i) {
              const DiffDrive::Sample& s = d.history(i);
              out.append(py::make_tuple(s.t, s.x, s.y, s.h));
            }
            return out;
          },
          "start"_a)
      .def_static("integrate", [](double x, double y, double h, double v, double w, double dt) {
        double nx, ny, nh;
        DiffDrive::integrate(x, y, h, v, w, dt, &nx, &ny, &nh);
        return py::make_tuple(nx, ny, nh);
      });

  // a DistanceSource (bound by hcsr04.cpp, with Echo): a C++ HcSr04 takes it
  py::class_<SonarArenaSource, DistanceSource>(m, "SonarArenaSource", "models/world.py SonarArenaSource")
      .def(py::init<const Arena&, const DiffDrive&, double, int, double, double>(), "arena"_a, "robot"_a,
           "cone_half_deg"_a = 15.0, "rays"_a = 7, "max_incidence_deg"_a = 60.0, "max_range_m"_a = 10.0,
           py::keep_alive<1, 2>(), py::keep_alive<1, 3>())
      .def_property_readonly("cone_half_deg", &SonarArenaSource::cone_half_deg)
      .def_property_readonly("rays", &SonarArenaSource::rays)
      .def_property_readonly("max_incidence_deg", &SonarArenaSource::max_incidence_deg)
      .def_property_readonly("max_range_m", &SonarArenaSource::max_range_m)
      .def_property_readonly("offsets", &SonarArenaSource::offsets)
      .def("echo_from", &SonarArenaSource::echo_from, "x"_a, "y"_a, "heading"_a)
      .def("set_mount", &SonarArenaSource::set_mount, "x"_a, "y"_a, "heading"_a,
           "The sensor's place on the robot: x forward, y left (m), heading (rad) relative to the robot's")
      .def("pose_at", [](const SonarArenaSource& s, int64_t t) { return pose_obj(s.pose_at(t)); }, "t_ns"_a)
      .def("at", &SonarArenaSource::at, "t_ns"_a);

  // timing helpers for the tests' benchmark (C++ loops, no Python in between)
  m.def(
      "_world_bench_echo",
      [](const SonarArenaSource& s, const std::vector<std::tuple<double, double, double>>& poses, int repeats) {
        auto t0 = std::chrono::steady_clock::now();
        double sink = 0.0;
        for (int r = 0; r < repeats; ++r)
          for (const auto& p : poses) {
            auto e = s.echo_from(std::get<0>(p), std::get<1>(p), std::get<2>(p));
            if (e) sink += e->distance_m;
          }
        auto t1 = std::chrono::steady_clock::now();
        double ns = double(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
        return py::make_tuple(ns / (double(repeats) * double(poses.size())), sink);
      },
      "source"_a, "poses"_a, "repeats"_a);
  m.def(
      "_world_bench_advance",
      [](DiffDrive& d, const std::vector<std::tuple<int64_t, int, int, int64_t>>& evs, int64_t step_ns, int steps) {
        // feed the events (sorted by t) in the step they fall in, then advance
        size_t k = 0;
        int64_t t = d.t_ns();
        auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < steps; ++i) {
          t += step_ns;
          while (k < evs.size() && std::get<0>(evs[k]) <= t) {
            d.on_pin_event(std::get<0>(evs[k]), std::get<1>(evs[k]), std::get<2>(evs[k]), std::get<3>(evs[k]));
            ++k;
          }
          d.advance(t);
        }
        auto t1 = std::chrono::steady_clock::now();
        return double(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count()) / double(steps);
      },
      "robot"_a, "events"_a, "step_ns"_a, "steps"_a);
}

}  // namespace kernel
}  // namespace rtod
