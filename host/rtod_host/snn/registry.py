"""Backend registry (re-exported by rtod_host.snn)."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Callable

from .base import Backend, Recording
from .network import NetworkError, NetworkSpec, load_network_toml

DEFAULT_BACKEND = "reference"


def _make_reference(spec: NetworkSpec, mode: str = "fixed", **options: Any):
    from .reference import ReferenceBackend
    return ReferenceBackend(spec, mode=mode, **options)


def _make_nest(spec: NetworkSpec, **options: Any):
    from .nest_backend import NestBackend
    return NestBackend(spec, **options)


def _make_spinnaker(spec: NetworkSpec, **options: Any):
    from .spinnaker_backend import SpinnakerBackend
    return SpinnakerBackend(spec, **options)


def _make_pynn_rtod(spec: NetworkSpec, mode: str = "fixed", **options: Any):
    from ..pynn.hosted import ScriptBackend
    return ScriptBackend(spec, mode=mode, **options)


BACKENDS: dict[str, Callable[..., Any]] = {
    "reference": _make_reference,
    "nest": _make_nest,
    "spinnaker": _make_spinnaker,
    # a PyNN network script (the spec's .script, else the default two-neuron
    # script) on the replica as a PyNN backend: rtod_host.pynn.hosted
    "pynn-rtod": _make_pynn_rtod,
}


def load_network(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> NetworkSpec:
    """The network a host runs: the default or the TOML file at `path`
    (network.load_network_toml), then `overrides`; a `.py` path is a PyNN
    network script: its description (rtod_host.pynn.hosted.script_spec, a
    NetworkSpec that also carries the script for backend pynn-rtod). Here
    and not in network.py, which the PyNN runner imports."""
    path = rig_network(path)
    if path is not None and Path(path).suffix == ".py":
        from ..pynn.hosted import script_spec
        return script_spec(Path(path), overrides)
    return load_network_toml(path, overrides)


#: The rig's own PyNN networks (pynn/networks/: two_neuron.py, tri_sonar.py):
#: a robot file's host network names one of them by its bare file name.
RIG_NETWORKS = Path(__file__).resolve().parents[1] / "pynn" / "networks"


def rig_network(path):
    """`path`, or the rig's own network of that bare file name (e.g.
    "tri_sonar.py", the three-sonar robot's) when no such file is here."""
    if isinstance(path, str) and "/" not in path and not Path(path).exists() and (RIG_NETWORKS / path).is_file():
        return str(RIG_NETWORKS / path)
    return path


def make_backend(name: str | None = None, spec: NetworkSpec | None = None, **options: Any) -> Backend:
    """Create a backend by name (reference | nest | spinnaker | pynn-rtod;
    default reference). Options go to its constructor, e.g. mode="fixed"|"float64"
    for reference, virtual_board=True for spinnaker. Backends with heavy
    dependencies import them only here."""
    name = name or DEFAULT_BACKEND
    try:
        factory = BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown SNN backend {name!r}; choose from {', '.join(BACKENDS)}") from None
    if not getattr(spec, "reducible", True) and name != "pynn-rtod":
        # a network script that is not the two-neuron topology (rtod_host.pynn.hosted)
        raise NetworkError(f"backend {name!r} runs the two-neuron network only; {spec.script} has "
                           f"{spec.reason} - use backend 'pynn-rtod'")
    return factory(spec or NetworkSpec(), **options)


__all__ = ["Backend", "Recording", "NetworkSpec", "NetworkError", "load_network", "make_backend", "BACKENDS",
           "DEFAULT_BACKEND"]
