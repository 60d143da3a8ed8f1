"""s16.15 / u0.32 fixed-point arithmetic of the SpiNNaker ARM968 cores, and the
on-chip constants of one IF_curr_exp neuron derived the way the chip derives
them (see /work/shared/spec/spynnaker-if-curr-exp.md and docs/snn.md).

Everything is plain Python ints holding the raw bit patterns:

- accum (s16.15): 32-bit signed, value = raw / 2**15;
- u0.32 ("unsigned long fract", decay/init): value = raw / 2**32;
- 1.0 in u0.32 is 0xFFFFFFFF (the largest u0.32, one ulp short of 1).

Rules (from the spec):
- encode: round-half-even(value * 32768) (Python's round() on the exact binary
  value of the float, which is round-half-even);
- accum * accum: full product, keep bits [46:15], i.e. floor(a*b / 2**15),
  then wrap to 32-bit signed;
- accum * u0.32: floor(x * d / 2**32);
- kdivk(a, b): floor((a << 15) / b);
- add / sub wrap to 32-bit signed.

The exponential (`exp_raw64`) is the chip's table-plus-short-series routine;
docs/snn.md explains how it was pinned down and what it reproduces.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import Decimal, ROUND_HALF_EVEN, localcontext

ACCUM_FRAC_BITS = 15
ACCUM_ONE = 1 << ACCUM_FRAC_BITS  # 32768
U032_ONE = 0xFFFFFFFF  # "1.0ulr" on the chip
INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
ACCUM_MAX = INT32_MAX / ACCUM_ONE
ACCUM_MIN = INT32_MIN / ACCUM_ONE


# --------------------------------------------------------------------------- basic ops

def wrap32(x: int) -> int:
    """Two's-complement wrap of an int to 32-bit signed (add/sub overflow)."""
    return ((x + 0x80000000) & 0xFFFFFFFF) - 0x80000000


def encode(value: float) -> int:
    """Host-side encoding of a parameter: round-half-even(value * 2**15).

    Raises ValueError if the value does not fit s16.15."""
    if not math.isfinite(value):
        raise ValueError(f"cannot encode non-finite value {value!r} as s16.15")
    raw = round(value * ACCUM_ONE)  # exact for binary floats, half-even
    if raw < INT32_MIN or raw > INT32_MAX:
        raise ValueError(f"{value!r} does not fit s16.15 (range {ACCUM_MIN} .. {ACCUM_MAX})")
    return raw


def to_float(raw: int) -> float:
    """accum raw -> float value."""
    return raw / ACCUM_ONE


def u032_to_float(raw: int) -> float:
    return raw / 4294967296.0


def mul_kk(a: int, b: int) -> int:
    """accum x accum: floor(a*b / 2**15) (bits [46:15] of the 64-bit product),
    wrapped to 32 bits, no rounding, no saturation."""
    return wrap32((a * b) >> 15)


def mul_ku(x: int, d: int) -> int:
    """accum x u0.32 -> accum: floor(x*d / 2**32) ("decay" multiply)."""
    return (x * d) >> 32


def kdivk(a: int, b: int) -> int:
    """accum / accum: floor((a << 15) / b)."""
    if b == 0:
        raise ZeroDivisionError("kdivk by zero")
    return wrap32((a << 15) // b)


def add(a: int, b: int) -> int:
    return wrap32(a + b)


def sub(a: int, b: int) -> int:
    return wrap32(a - b)


# --------------------------------------------------------------------------- exp

def _round_half_even(d: Decimal) -> int:
    return int(d.to_integral_value(rounding=ROUND_HALF_EVEN))


def _build_tables() -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The two tables of the chip's exp routine, computed (not typed in):

    - EXP_INT[z + 13] = round-half-even(e**z * 2**32) for z = -13 .. 12 (the
      integer part of the argument);
    - ONE_MINUS_EXP_SIXTEENTH[i] = round-half-even((1 - e**(-i/16)) * 2**32)
      for i = 0 .. 15 (the top 4 fraction bits).
    """
    with localcontext() as ctx:
        ctx.prec = 50
        ints = tuple(_round_half_even(Decimal(z).exp() * (1 << 32)) for z in range(-13, 13))
        mids = tuple(_round_half_even((1 - (Decimal(-i) / 16).exp()) * (1 << 32)) for i in range(16))
    return ints, mids


EXP_INT, ONE_MINUS_EXP_SIXTEENTH = _build_tables()

# The "short series": a quadratic c0 + t*(c1 - c2*t) ~ 1 - e**(-t) for
# t = low 11 fraction bits / 2**15, t in [0, 1/16), coefficients in u0.32.
# These three numbers are the chip's own (a minimax-type fit). A Remez fit of
# the same form on [0, 1/16] computed here lands within 1, 18 and 230 ulp of
# them, which is not close enough for bit equality, so they are facts of the
# routine rather than something that can be re-derived (docs/snn.md).
SERIES_C0 = 5294
SERIES_C1 = 4293434720
SERIES_C2 = 2081624032

EXP_ARG_MAX_RAW = 363408  # above: saturate (e**11.09 no longer fits s16.15)
EXP_ARG_MIN_RAW = -340695  # below: 0


def _round64(x: int) -> int:
    """Treat x as 32.32 and round to the integer part: the fraction counts as
    a half when it is >= 0x7FFFFFFF (the chip's rule, one ulp below a half)."""
    r = x >> 32
    if (x & 0xFFFFFFFF) >= 0x7FFFFFFF:
        r += 1
    return r


def _scale64(x: int, y: int) -> int:
    """x (64-bit, 32.32) times y (u0.32): the low word's product is rounded
    by _round64, the high word's is exact."""
    return _round64((x & 0xFFFFFFFF) * y) + (x >> 32) * y


def _series(y: int) -> int:
    """1 - e**(-y / 2**32) for y < 2**28, in u0.32, truncating multiplies
    (32-bit unsigned arithmetic)."""
    t = (SERIES_C1 - ((SERIES_C2 * y) >> 32)) & 0xFFFFFFFF
    t = (t * y) >> 32
    return (t + SERIES_C0) & 0xFFFFFFFF


def exp_raw64(n: int) -> int:
    """e**(n / 2**15) as an unsigned 32.32 fixed-point number (2**32 = 1.0).

    The argument n is already an accum (truncated to s16.15 by whoever
    computed it, e.g. kdivk(dt, tau) = 327 for 0.01). Split n = z + f/2**15
    with z = floor; when f > 0 use z + 1 and the *negative* remainder
    -(2**15 - f)/2**15 so that only e**(-r) with r in (0, 1) is needed:

        e**x = EXP_INT[z] * (1 - m[r_hi4]) * (1 - series(r_lo11))

    where m[i] = 1 - e**(-i/16) and series ~ 1 - e**(-t), t < 1/16. Each
    product is a _scale64 (one rounding of the low word, see _round64)."""
    z = n >> 15
    f = n - (z << 15)
    if f > 0:
        z += 1
        f = 32768 - f
        t = EXP_INT[13 + z]
        t -= _scale64(t, ONE_MINUS_EXP_SIXTEENTH[f >> 11])
        y = (f & 0x7FF) << 17
        t -= _scale64(t, _series(y))
        return t
    return EXP_INT[13 + z]


def expk(n: int) -> int:
    """accum -> accum exponential (the chip's expk), with its saturation."""
    if n > EXP_ARG_MAX_RAW:
        return INT32_MAX
    if n < EXP_ARG_MIN_RAW:
        return 0
    return exp_raw64(n) >> 17


def expulr(n: int) -> int:
    """accum -> u0.32 exponential (the chip's expulr), for n <= 0."""
    if n > 0:
        raise ValueError("expulr needs a non-positive argument (result < 1)")
    if n < EXP_ARG_MIN_RAW:
        return 0
    # as on the chip, the 32.32 result is cut to its low word: e**0 = 2**32
    # would become 0 (network.py keeps tau < 2**15 * dt so that n < 0).
    return exp_raw64(n) & 0xFFFFFFFF


# --------------------------------------------------------------------------- constants

@dataclass(frozen=True)
class ChipConstants:
    """What the chip holds for one IF_curr_exp neuron (raw ints) and the
    float values they stand for."""

    dt_raw: int
    R_raw: int  # accum, MOhm
    exp_TC_raw: int  # accum
    decay_exc_raw: int  # u0.32
    init_exc_raw: int  # u0.32
    decay_inh_raw: int
    init_inh_raw: int
    T_refract: int  # ticks
    v_rest_raw: int
    v_reset_raw: int
    v_thresh_raw: int
    i_offset_raw: int
    weight_units: int  # 16-bit ring-buffer weight
    weight_shift: int  # ring-buffer left shift
    weight_input_raw: int  # accum input one spike puts in the ring slot
    increment_raw: int  # accum: I_exc += this per spike = weight_input * init

    @property
    def R(self) -> float:
        return to_float(self.R_raw)

    @property
    def exp_TC(self) -> float:
        return to_float(self.exp_TC_raw)

    @property
    def decay(self) -> float:
        return u032_to_float(self.decay_exc_raw)

    @property
    def init(self) -> float:
        return u032_to_float(self.init_exc_raw)

    @property
    def increment_nA(self) -> float:
        return to_float(self.increment_raw)

    @property
    def weight_nA(self) -> float:
        return to_float(self.weight_input_raw)


def quantise_weight(weight_nA: float, shift: int) -> int:
    """16-bit synaptic-matrix weight: round-half-even(w * 2**(15 - shift)),
    i.e. a resolution of 2**-(15 - shift) nA; 0xFFFF at most."""
    if weight_nA < 0:
        raise ValueError("only excitatory (non-negative) weights are modelled")
    units = round(weight_nA * (1 << (ACCUM_FRAC_BITS - shift)))
    if units > 0xFFFF:
        raise ValueError(
            f"weight {weight_nA} nA does not fit 16 bits with shift {shift} "
            f"(max {0xFFFF / (1 << (ACCUM_FRAC_BITS - shift))} nA)")
    return units


def synapse_decay_init(tau_raw: int, dt_raw: int) -> tuple[int, int]:
    """decay = expulr(-kdivk(dt, tau)); init = kdivk(tau, dt) x (1.0ulr - decay)
    with the accum x u0.32 multiply (so init is u0.32 again: for tau/dt = 5
    exactly, init = 5 * (0xFFFFFFFF - decay))."""
    ts_over_tau = kdivk(dt_raw, tau_raw)
    decay = expulr(-ts_over_tau)
    inv_decay = U032_ONE - decay
    tau_over_ts = kdivk(tau_raw, dt_raw)
    init = (tau_over_ts * inv_decay) >> 15  # s16.15 x u0.32 -> u0.32
    if init > U032_ONE:
        # tau/dt * (1 - decay) < 1 always holds mathematically; guard the format
        init = U032_ONE
    return decay, init


def chip_constants(cell: dict, weight_nA: float, dt_ms: float, weight_shift: int = 1) -> ChipConstants:
    """Derive the on-chip constants from PyNN IF_curr_exp parameters."""
    dt = encode(dt_ms)
    tau_m = encode(cell["tau_m"])
    cm = encode(cell["cm"])
    R = kdivk(tau_m, cm)
    exp_TC = expk(-kdivk(dt, tau_m))
    dec_e, init_e = synapse_decay_init(encode(cell["tau_syn_E"]), dt)
    dec_i, init_i = synapse_decay_init(encode(cell["tau_syn_I"]), dt)
    tr = encode(cell["tau_refrac"])
    # the chip's lif_ceil_accum(kdivk(tau_refrac, dt)): the quotient is
    # truncated to s16.15 before the ceil (the same as ceil(tr / dt) for
    # dt <= 1 ms, where a fraction is never below 2^-15)
    q = kdivk(tr, dt)
    T_refract = (q >> 15) + (1 if q & 0x7FFF else 0)
    units = quantise_weight(weight_nA, weight_shift)
    w_in = units << weight_shift
    return ChipConstants(
        dt_raw=dt, R_raw=R, exp_TC_raw=exp_TC,
        decay_exc_raw=dec_e, init_exc_raw=init_e, decay_inh_raw=dec_i, init_inh_raw=init_i,
        T_refract=T_refract,
        v_rest_raw=encode(cell["v_rest"]), v_reset_raw=encode(cell["v_reset"]),
        v_thresh_raw=encode(cell["v_thresh"]), i_offset_raw=encode(cell["i_offset"]),
        weight_units=units, weight_shift=weight_shift, weight_input_raw=w_in,
        increment_raw=mul_ku(w_in, init_e),
    )


@dataclass(frozen=True)
class IdealConstants:
    """float64 constants of the same update (no quantisation anywhere)."""

    R: float
    exp_TC: float
    decay: float
    init: float
    T_refract: int
    increment_nA: float


def ideal_constants(cell: dict, weight_nA: float, dt_ms: float) -> IdealConstants:
    decay = math.exp(-dt_ms / cell["tau_syn_E"])
    init = (cell["tau_syn_E"] / dt_ms) * (1.0 - decay)
    tr = cell["tau_refrac"]
    return IdealConstants(
        R=cell["tau_m"] / cell["cm"],
        exp_TC=math.exp(-dt_ms / cell["tau_m"]),
        decay=decay, init=init,
        T_refract=math.ceil(tr / dt_ms - 1e-12) if tr > 0 else 0,
        increment_nA=weight_nA * init,
    )
