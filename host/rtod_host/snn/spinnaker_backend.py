"""Backend `spinnaker`: the network on a SpiNNaker board through pyNN.spiNNaker
(sPyNNaker 7.x), with live injection and live output.

    injector: SpikeInjector (live input, EIEIO over UDP, key from the database
              handshake) --StaticSynapse(weight, delay)--> output: IF_curr_exp
    output:   activate_live_output_for(...) -> SpynnakerLiveSpikesConnection
              receive callback (time_ms, neuron_ids)

On a real board the simulation runs in real time: `sim.run(duration)` is
started in a background thread once (the connection's start/resume callback
tells when the board is running); `inject()` sends one spike at once with
`conn.send_spike("injector", 0)`; `step()` is driven by the wall clock - it
does not compute anything, it returns the output spikes *received from the
board since the previous call* (their board stamps are in recording().spikes_ms)
and advances t_ms by one. The caller paces it (the host runtime's 1 ms tick).

With `virtual_board=True` sPyNNaker maps the network and completes setup/run/
end without hardware; nothing executes, no spikes come back (and the live
output connection cannot be opened: with a receive label it would wait
forever for a board to answer its tag update, so in virtual mode the
connection is send-only and the database confirmation wait is switched off).

Configuration: sPyNNaker needs ~/.spynnaker.cfg (see `CFG_TEMPLATE`); this
module checks for it and raises SpinnakerConfigError with what to put there.
"""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np

from .base import Recording
from .network import NetworkSpec

CFG_PATH = Path("~/.spynnaker.cfg").expanduser()
CFG_TEMPLATE = """[Machine]
# IP address or host name of the board's Ethernet chip (SpiNN-3 default 192.168.240.253)
machine_name = {machine_name}
# 3 = SpiNN-3 (4 chips), 5 = SpiNN-5 (48 chips)
version = {version}
# True: map only, no board (nothing executes)
virtual_board = {virtual_board}
"""


class SpinnakerUnavailable(RuntimeError):
    pass


class SpinnakerConfigError(RuntimeError):
    pass


def _import_spinnaker():
    try:
        import pyNN.spiNNaker as sim  # needs sPyNNaker
    except Exception as e:
        raise SpinnakerUnavailable(
            "backend 'spinnaker' needs sPyNNaker 7.x (pip install 'sPyNNaker==1!7.4.1' 'PyNN==0.13.0', "
            f"the project's 'spinnaker' extra; about 400 MB): {type(e).__name__}: {e}") from e
    return sim


def check_config(path: Path | None = None) -> Path:
    """Raise SpinnakerConfigError unless ~/.spynnaker.cfg exists with a [Machine] section."""
    p = path or Path(os.path.expanduser("~/.spynnaker.cfg"))
    if not p.is_file() or "[Machine]" not in p.read_text(errors="replace"):
        raise SpinnakerConfigError(
            f"sPyNNaker needs {p} with a [Machine] section, e.g.\n\n"
            + CFG_TEMPLATE.format(machine_name="192.168.240.253", version=3, virtual_board="False")
            + "\n(or virtual_board = True and machine_name = None to map without a board); "
              "`write_config()` in rtod_host.snn.spinnaker_backend writes one.")
    return p


def write_config(machine_name: str | None = "192.168.240.253", version: int = 3, virtual_board: bool = False,
                 path: Path | None = None, overwrite: bool = False) -> Path:
    p = path or Path(os.path.expanduser("~/.spynnaker.cfg"))
    if p.exists() and not overwrite:
        raise SpinnakerConfigError(f"{p} exists; pass overwrite=True to replace it")
    p.write_text(CFG_TEMPLATE.format(machine_name=machine_name or "None", version=version,
                                     virtual_board=str(bool(virtual_board))))
    return p


class SpinnakerBackend:
    name = "spinnaker"

    def __init__(self, spec: NetworkSpec | None = None, duration_ms: float = 3_600_000.0,
                 virtual_board: bool | None = None, machine_name: str | None = None, version: int | None = None,
                 start_timeout_s: float = 120.0, record_v: bool = False):
        self.spec = spec or NetworkSpec()
        check_config()
        sim = _import_spinnaker()
        self._sim = sim
        from spinn_utilities.config_holder import get_config_bool, set_config
        self.duration_ms = float(duration_ms)
        self._lock = threading.Lock()
        self._received: list[int] = []  # board stamps not yet returned by step()
        self._spikes: list[int] = []
        self._inputs: list[int] = []
        self._t = 0
        self._started = threading.Event()
        self._run_error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._closed = False
        self.start_timeout_s = start_timeout_s

        setup_kw = {"timestep": self.spec.dt_ms}
        sim.setup(**setup_kw)
        if machine_name is not None:
            set_config("Machine", "machine_name", machine_name)
        if version is not None:
            set_config("Machine", "version", str(version))
        if virtual_board is not None:
            set_config("Machine", "virtual_board", str(bool(virtual_board)))
        self.virtual = bool(get_config_bool("Machine", "virtual_board"))
        if self.virtual:
            set_config("Database", "wait_on_confirmation", "False")
        ext = sim.external_devices
        self._conn = ext.SpynnakerLiveSpikesConnection(
            send_labels=["injector"], receive_labels=None if self.virtual else ["output"], local_port=None)
        self._inj = sim.Population(1, ext.SpikeInjector(database_notify_port_num=self._conn.local_port),
                                   label="injector")
        self._out = sim.Population(1, sim.IF_curr_exp(**self.spec.cell), label="output")
        sim.Projection(self._inj, self._out, sim.FromListConnector([(0, 0)]),
                       synapse_type=sim.StaticSynapse(weight=self.spec.weight_nA, delay=self.spec.delay_ms),
                       receptor_type="excitatory")
        self._out.record(["spikes", "v"] if record_v else ["spikes"])
        ext.activate_live_output_for(self._out, database_notify_port_num=self._conn.local_port)
        self._conn.add_start_resume_callback("injector", self._on_start)
        if not self.virtual:
            self._conn.add_receive_callback("output", self._on_receive)

    # callbacks run on sPyNNaker's threads
    def _on_start(self, label, conn) -> None:
        self._started.set()

    def _on_receive(self, label, time_ms, neuron_ids) -> None:
        with self._lock:
            for _ in neuron_ids:
                self._received.append(int(time_ms))

    def _run(self) -> None:
        try:
            self._sim.run(self.duration_ms)
        except BaseException as e:  # reported by step()/close()
            self._run_error = e
        finally:
            self._started.set()

    def start(self) -> None:
        """Map, load and start the board (background thread); on a real board,
        wait until the start callback fires."""
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name="spinnaker-run", daemon=True)
        self._thread.start()
        if self.virtual:
            self._thread.join()
        elif not self._started.wait(self.start_timeout_s):
            raise TimeoutError(f"board did not start within {self.start_timeout_s} s")
        if self._run_error:
            raise self._run_error

    @property
    def t_ms(self) -> int:
        return self._t

    def inject(self) -> None:
        if self._thread is None:
            self.start()
        self._inputs.append(self._t)
        if not self.virtual:
            self._conn.send_spike("injector", 0)

    def step(self) -> list[int]:
        """Wall-clock driven: the output spikes received since the last call."""
        if self._thread is None:
            self.start()
        if self._run_error:
            raise self._run_error
        with self._lock:
            got, self._received = self._received, []
        self._spikes.extend(got)
        self._t += 1
        return [0] * len(got)

    def run_done(self) -> bool:
        return self._thread is not None and not self._thread.is_alive()

    def recording(self) -> Recording:
        e = np.zeros(0, dtype=np.int64)
        return Recording(times_ms=e, v=np.zeros(0), gsyn_exc=np.zeros(0),
                         spikes_ms=np.asarray(sorted(self._spikes), dtype=np.int64),
                         input_spikes_ms=np.asarray(self._inputs, dtype=np.int64))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self._thread is not None and self._thread.is_alive():
                # a real board: stop the run as soon as possible
                try:
                    self._sim.external_devices.request_stop()
                except Exception:
                    pass
                self._thread.join(timeout=30)
            self._sim.end()
        finally:
            try:
                self._conn.close()
            except Exception:
                pass
        time.sleep(0)
