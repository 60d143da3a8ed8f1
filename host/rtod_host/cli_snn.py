"""`rtod snn ...`: drive the SNN model, show the chip's constants, firing windows.

    rtod snn response [--isi-ms X[,Y...] | --train t1,t2,... | --tof-us T] [--duration-ms D]
                      [--mode fixed|float64] [--backend reference|nest|pynn-rtod]
                      [--config FILE | --network FILE.toml|SCRIPT.py] [--param name=value ...] [--json]
    rtod snn constants [--mode fixed|float64] [--config FILE] [--param ...] [--json]
    rtod snn windows [--mode ...] [--config FILE] [--param ...] [--max-isi N] [--out PNG] [--json]

Exit codes: 0 ok, 2 bad input (message on stderr), 3 backend unavailable.
"""
from __future__ import annotations

import argparse
import json
import sys

from .snn.network import NetworkError, parse_param
from .snn.registry import load_network


def _isi_ticks_from_tof(tof_us: float) -> int:
    """ISI = (tof/5883)^2 + 0.001 s on the 1 ms grid (the encoder's rule)."""
    from .encoder import isi_ticks
    return isi_ticks(tof_us)


class _BadInput(Exception):
    pass


def _spec(args):
    overrides = {}
    for p in args.param or []:
        name, value = parse_param(p)
        overrides[name] = value
    spec = load_network(args.config, overrides)
    if not getattr(spec, "reducible", True) and getattr(args, "backend", None) != "pynn-rtod":
        # a PyNN network script that is not the two-neuron network (rtod_host.pynn.hosted)
        raise NetworkError(f"{spec.script} is not the two-neuron network ({spec.reason}); "
                           f"run it with rtod snn response --backend pynn-rtod")
    return spec


def _parse_train(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise _BadInput(f"--train: {part!r} is not a number (expected comma-separated ms, e.g. 10,20,35)") from None
        if v != int(v) or v < 0:
            raise _BadInput(f"--train: {part!r} must be a whole, non-negative number of ms (the 1 ms grid)")
        out.append(int(v))
    if not out:
        raise _BadInput("--train: no spike times given")
    return sorted(out)


def _isi_list(text: str) -> list[float]:
    """--isi-ms: one ISI, or one per injector neuron (comma separated)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()] or [float(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ms, e.g. 20 or 100,200, got {text!r}") from None


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mode", choices=("fixed", "float64"), default="fixed",
                   help="reference arithmetic: fixed = bit-faithful s16.15 (default), float64 = ideal")
    p.add_argument("--config", "--network", dest="config", metavar="FILE",
                   help="network TOML or PyNN network script (.py, e.g. examples/two_neuron.py) "
                        "(default: rtod_host/snn/default_network.toml)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="override a network parameter (cell keys such as v_thresh, or weight_nA, delay_ms, ...)")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def register(subparsers) -> None:
    p = subparsers.add_parser("snn", help="SNN model: response to input, chip constants, firing windows")
    sub = p.add_subparsers(dest="snn_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])

    r = sub.add_parser("response", help="drive the output neuron with an input train, print its output")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--isi-ms", type=_isi_list, metavar="MS[,MS...]",
                   help="constant input ISI in ms (first spike one ISI after 0); with --backend pynn-rtod one "
                        "per injector neuron, or one for all")
    g.add_argument("--train", help="input spike ticks in ms, comma separated")
    g.add_argument("--tof-us", type=float, help="ToF in us -> ISI = (tof/5883)^2 + 0.001 s on the 1 ms grid")
    r.add_argument("--duration-ms", type=int, default=2000)
    r.add_argument("--backend", choices=("reference", "nest", "pynn-rtod"), default="reference",
                   help="pynn-rtod: the network script (--network) on the replica as a PyNN backend")
    _common(r)
    r.set_defaults(func=cmd_response)

    c = sub.add_parser("constants", help="on-chip constants and the per-spike current increment")
    _common(c)
    c.set_defaults(func=cmd_constants)

    w = sub.add_parser("windows", help="minimum firing potential, firing window, threshold ISI")
    _common(w)
    w.add_argument("--max-isi", type=int, default=300, help="largest constant ISI checked (ms)")
    w.add_argument("--duration-ms", type=int, default=3000)
    w.add_argument("--out", metavar="PNG", help="plot the window and the ISI check (matplotlib)")
    w.set_defaults(func=cmd_windows)


def _fail(msg: str) -> int:
    print(f"rtod snn: {msg}", file=sys.stderr)
    return 2


def cmd_response(args) -> int:
    try:
        spec = _spec(args)
        if args.duration_ms is None or args.duration_ms < 1:
            raise _BadInput("--duration-ms must be >= 1")
        D = args.duration_ms
        from .snn.reference import constant_isi_train
        trains = None
        if args.train is not None:
            train = _parse_train(args.train)
            late = [t for t in train if t >= D]
            if late:
                raise _BadInput(f"--train: spike at {late[0]} ms is outside the run (--duration-ms {D}: "
                                f"ticks 0..{D - 1})")
        elif args.tof_us is not None:
            if args.tof_us < 0:
                raise _BadInput("--tof-us must be >= 0")
            train = constant_isi_train(_isi_ticks_from_tof(args.tof_us), D)
        else:
            isis = [20.0] if args.isi_ms is None else args.isi_ms
            for isi in isis:
                if isi < 1 or isi != int(isi):
                    raise _BadInput("--isi-ms must be a whole number of ms >= 1 (the 1 ms grid)")
            trains = [constant_isi_train(int(isi), D) for isi in isis]
            train = trains[0]
            if len(trains) > 1 and args.backend != "pynn-rtod":
                raise _BadInput("several --isi-ms values (one per injector neuron) need --backend pynn-rtod")
    except (NetworkError, _BadInput, ValueError) as e:
        return _fail(str(e))
    from .snn.registry import make_backend
    from .snn.reference import run_train_on
    outputs = None
    if args.backend == "pynn-rtod":
        try:
            rec, outputs = _run_pynn(spec, args.mode, trains or [train], D)
        except (NetworkError, _BadInput, ValueError) as e:
            return _fail(str(e))
        mode = args.mode
    elif args.backend == "nest":
        try:
            b = make_backend("nest", spec)
        except RuntimeError as e:
            print(f"rtod snn: {e}", file=sys.stderr)
            return 3
        try:
            rec = b.run_train(train, D)
        finally:
            b.close()
        mode = "nest"
    else:
        b = make_backend("reference", spec, mode=args.mode)
        rec = run_train_on(b, train, D)
        mode = args.mode
    from .snn.windows import firing_window, minimum_firing_potential
    ref_mode = args.mode
    two_neuron = getattr(spec, "reducible", True)  # a network script may be a bigger network
    vmin = minimum_firing_potential(spec, 0.0, ref_mode) if two_neuron else None
    win = firing_window(spec, mode=ref_mode) if two_neuron else None
    import numpy as np
    v = rec.v[~np.isnan(rec.v)] if len(rec.v) else rec.v
    out = {
        "backend": args.backend, "mode": mode, "duration_ms": D,
        "input_spikes_ms": [int(x) for x in rec.input_spikes_ms],
        "output_spikes_ms": [int(x) for x in rec.spikes_ms],
        "n_output": int(len(rec.spikes_ms)),
        "v_min_mV": float(v.min()) if len(v) else None,
        "v_max_mV": float(v.max()) if len(v) else None,
        "v_final_mV": float(v[-1]) if len(v) else None,
        "min_firing_potential_mV": vmin,
        "firing_window_from_rest_ms": win.length_ms if win else None,
        "epsp_peak_from_rest_mV": win.peak_mV if win else None,
    }
    if outputs is not None:
        out["network"] = str(getattr(spec, "script", "") or "default two-neuron script")
        out["outputs"] = outputs
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"backend {args.backend} ({mode}), {D} ms, {len(out['input_spikes_ms'])} input spikes")
    ins = out["input_spikes_ms"]
    print("input  spikes (ms):", _short(ins))
    print("output spikes (ms):", _short(out["output_spikes_ms"]), f"({out['n_output']})")
    for o in outputs or []:
        if len(outputs) > 1 or o["size"] > 1:
            for nid, ticks in o["spikes_ms"].items():
                print(f"  {o['label']}[{int(nid) - o['first_id']}] (output id {nid}):", _short(ticks))
    if out["v_min_mV"] is not None:
        print(f"v: min {out['v_min_mV']:.6f}  max {out['v_max_mV']:.6f}  final {out['v_final_mV']:.6f} mV")
    if win is None:
        return 0
    print(f"minimum firing potential (one spike, I=0): {vmin:.6f} mV; "
          f"firing window after a spike from rest: {win.length_ms} ms (EPSP peak {win.peak_mV:.6f} mV "
          f"{win.peak_tick} ms after the injection)")
    return 0


def _run_pynn(spec, mode: str, trains: list[list[int]], D: int):
    """Drive a network script (backend pynn-rtod) with one train per injector
    neuron (one train: every neuron gets it); returns the Recording (v of
    the first output neuron) and the spikes of every live-output population."""
    from .snn.registry import make_backend
    b = make_backend("pynn-rtod", spec, mode=mode)
    try:
        n_inj = b.injector.size
        if len(trains) == 1:
            trains = trains * n_inj
        elif len(trains) != n_inj:
            raise _BadInput(f"{len(trains)} ISIs given for injector {b.injector.label!r} of {n_inj} neurons")
        by_tick: dict[int, list[int]] = {}
        for neuron, tr in enumerate(trains):
            for t in tr:
                by_tick.setdefault(int(t), []).append(neuron)
        got: dict[int, list[int]] = {}
        for k in range(D):
            if k in by_tick:
                b.inject_neurons(by_tick[k])
            for nid in b.step():
                got.setdefault(nid, []).append(k)
        rec = b.recording()
        outputs = [{"label": q.label, "first_id": first, "size": q.size,
                    "spikes_ms": {str(first + i): got.get(first + i, []) for i in range(q.size)}}
                   for q, first in b._net.outputs]
    finally:
        b.close()
    return rec, outputs


def _short(xs: list, n: int = 20) -> str:
    if len(xs) <= n:
        return " ".join(str(x) for x in xs) or "-"
    return " ".join(str(x) for x in xs[:n]) + f" ... {xs[-1]}"


def cmd_constants(args) -> int:
    try:
        spec = _spec(args)
    except (NetworkError, ValueError) as e:
        return _fail(str(e))
    from .snn.fixed import chip_constants, ideal_constants
    try:
        c = chip_constants(spec.cell, spec.weight_nA, spec.dt_ms, spec.weight_shift)
    except ValueError as e:
        return _fail(str(e))
    ideal = ideal_constants(spec.cell, spec.weight_nA, spec.dt_ms)
    if args.mode == "fixed":
        out = {
            "mode": "fixed",
            "R": c.R, "exp_TC": c.exp_TC, "decay": c.decay, "init": c.init, "increment_nA": c.increment_nA,
            "T_refract": c.T_refract, "weight_nA": c.weight_nA,
            "R_raw": c.R_raw, "exp_TC_raw": c.exp_TC_raw, "decay_raw": c.decay_exc_raw, "init_raw": c.init_exc_raw,
            "increment_raw": c.increment_raw, "weight_units": c.weight_units, "weight_shift": c.weight_shift,
            "v_thresh_raw": c.v_thresh_raw, "v_rest_raw": c.v_rest_raw, "v_reset_raw": c.v_reset_raw,
            "i_offset_raw": c.i_offset_raw,
            "formats": {"R": "s16.15", "exp_TC": "s16.15", "decay": "u0.32", "init": "u0.32", "increment": "s16.15"},
        }
    else:
        out = {"mode": "float64", "R": ideal.R, "exp_TC": ideal.exp_TC, "decay": ideal.decay, "init": ideal.init,
               "increment_nA": ideal.increment_nA, "T_refract": ideal.T_refract, "weight_nA": spec.weight_nA}
    out["ideal"] = {"R": ideal.R, "exp_TC": ideal.exp_TC, "decay": ideal.decay, "init": ideal.init,
                    "increment_nA": ideal.increment_nA}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"mode {out['mode']}  (tau_m {spec.cell['tau_m']}, cm {spec.cell['cm']}, tau_syn_E {spec.cell['tau_syn_E']}, "
          f"dt {spec.dt_ms}, weight {spec.weight_nA} nA)")
    rows = [("R", "R_raw", 15), ("exp_TC", "exp_TC_raw", 15), ("decay", "decay_raw", 32), ("init", "init_raw", 32),
            ("increment_nA", "increment_raw", 15)]
    for name, raw, bits in rows:
        chip = f"{out[raw]} / 2^{bits}" if raw in out else ""
        print(f"  {name:13s} {out[name]:.10f}  {chip:22s} ideal {out['ideal'][name]:.10f}")
    print(f"  T_refract     {out['T_refract']} ticks")
    return 0


def cmd_windows(args) -> int:
    try:
        spec = _spec(args)
        if args.max_isi < 1:
            raise _BadInput("--max-isi must be >= 1")
    except (NetworkError, _BadInput, ValueError) as e:
        return _fail(str(e))
    from .snn.windows import check_prediction, firing_window, minimum_firing_potential
    vmin = minimum_firing_potential(spec, 0.0, args.mode)
    win = firing_window(spec, mode=args.mode)
    checks = check_prediction(spec, range(1, args.max_isi + 1), args.duration_ms, args.mode)
    firing = [isi for isi, _p, s in checks if s]
    mismatch = [isi for isi, p, s in checks if p != s]
    out = {"mode": args.mode, "min_firing_potential_mV": vmin, "window_from_rest_ms": win.length_ms,
           "epsp_peak_mV": win.peak_mV, "epsp_peak_tick": win.peak_tick,
           "largest_firing_isi_ms": max(firing) if firing else 0, "prediction_mismatches": mismatch}
    if args.out:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except Exception as e:
            return _fail(f"--out needs matplotlib: {e}")
        fig, ax = plt.subplots(2, 1, figsize=(8, 6))
        from .snn.reference import ReferenceBackend
        b = ReferenceBackend(spec, args.mode)
        rec = b.run_train([0], 400)
        ax[0].plot(rec.times_ms, rec.v, label="V after one input spike at 0")
        ax[0].axhline(vmin, color="r", ls="--", label="minimum firing potential")
        ax[0].axhline(spec.cell["v_thresh"], color="k", ls=":", label="threshold")
        ax[0].axvspan(1, win.length_ms, color="g", alpha=0.15, label=f"firing window ({win.length_ms} ms)")
        ax[0].set_xlabel("ms"); ax[0].set_ylabel("mV"); ax[0].legend(fontsize=7)
        ax[1].plot([c[0] for c in checks], [int(c[2]) for c in checks], ".", label="simulated: output")
        ax[1].plot([c[0] for c in checks], [0.5 * int(c[1]) for c in checks], "x", label="predicted (x0.5)")
        ax[1].set_xlabel("constant input ISI (ms)"); ax[1].legend(fontsize=7)
        fig.tight_layout(); fig.savefig(args.out); plt.close(fig)
        out["plot"] = args.out
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"mode {args.mode}: minimum firing potential {vmin:.6f} mV; EPSP from rest peaks at {win.peak_mV:.6f} mV "
          f"{win.peak_tick} ms after the injection; firing window from rest {win.length_ms} ms")
    print(f"constant ISIs 1..{args.max_isi} ms over {args.duration_ms} ms: output for ISI <= "
          f"{out['largest_firing_isi_ms']} ms; window prediction disagrees at {mismatch or 'none'}")
    if args.out:
        print(f"plot: {args.out}")
    return 0
