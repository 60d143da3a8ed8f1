"""sPyNNaker names the replica does not implement: each is a class or
function that raises NotImplementedError naming itself (so a script stops
with a clear message, not an AttributeError)."""
from __future__ import annotations


def missing(name: str, where: str = "", hint: str = ""):
    full = f"{where}.{name}" if where else name

    def __init__(self, *args, **kwargs):
        raise NotImplementedError(f"{full} is not implemented by rtod_host.pynn (the sPyNNaker replica)"
                                  + (f"; {hint}" if hint else "") + " (docs/snn.md)")

    return type(name, (), {"__init__": __init__, "__doc__": f"sPyNNaker's {full}: not implemented here."})


def install(namespace: dict, names, where: str = "", hint: str = "") -> list:
    for n in names:
        namespace[n] = missing(n, where, hint)
    return list(names)
