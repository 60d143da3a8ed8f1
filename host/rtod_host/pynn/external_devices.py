"""sPyNNaker 7's live I/O API (`pyNN.spiNNaker.external_devices`) on the
replica: SpikeInjector, activate_live_output_for, SpynnakerLiveSpikesConnection,
request_stop, run_forever, with sPyNNaker's call signatures.

There is no board and no UDP: a connection talks to the simulator in this
process. When a run starts, every open connection of this network (made since its
setup(), or whose local_port was given to SpikeInjector /
activate_live_output_for here, or made earlier with labels that all fit)
is bound to it, as the database handshake binds it on a board: its send
labels must be SpikeInjector populations and its receive labels populations
activated for live output (otherwise ConfigurationError). Then, as sPyNNaker does:

- init callbacks: (label, n_neurons, run_time_ms, machine_timestep_ms), once;
- start/resume callbacks: (label, connection) on their own thread at every
  run start (a network script loaded by the host stack is driven by the
  rig's encoder instead, so its start callbacks are not called there);
- receive callbacks: (label, time, neuron_ids) for every tick in which
  neurons of a live-output population spiked, `time` being the tick
  (= ms at the usual 1 ms step); on their own thread in real time, in the
  simulation's thread in lockstep;
- pause/stop callbacks: (label, connection) on their own thread after each run.

Keys: the replica has no routing keys; callbacks always get atom ids
(translate_key is accepted and ignored).
"""
from __future__ import annotations

import itertools
import threading

from .simulator import ConfigurationError, state
from .standardmodels import SpikeInjector as _SpikeInjectorType

NOTIFY_PORT = 19999
_registry: list = []  # open connections, in creation order
_ports = itertools.count(40000)
_serials = itertools.count(1)


def open_connections(since: int = 0) -> list:
    """Open connections (made after serial `since`); closed ones are dropped."""
    _registry[:] = [c for c in _registry if not c._closed]
    return [c for c in _registry if c._serial > since]


def last_serial() -> int:
    return _registry[-1]._serial if _registry else 0


def _port_used(port) -> None:
    if port is not None:
        state.notify_ports.add(int(port))


def SpikeInjector(notify: bool = True, database_notify_host=None, database_notify_port_num=None,  # noqa: N802
                  database_ack_port_num=None):
    """The live input cell type: Population(n, SpikeInjector(...), label=...)."""
    _port_used(database_notify_port_num)
    return _SpikeInjectorType(notify, database_notify_host, database_notify_port_num, database_ack_port_num)


def activate_live_output_for(population, *, database_notify_host=None, database_notify_port_num=None,
                             database_ack_port_num=None, port=None, host=None, tag=None, strip_sdp=True,
                             use_prefix=False, key_prefix=None, prefix_type=None, message_type=None,
                             right_shift=0, payload_as_time_stamps=True, notify=True, use_payload_prefix=True,
                             payload_prefix=None, payload_right_shift=0, number_of_packets_sent_per_time_step=0,
                             translate_keys=False, partition_ids=None) -> None:
    """Send the population's spikes, as they happen, to live connections
    that list its label in receive_labels."""
    from .populations import Population

    if not isinstance(population, Population):
        raise TypeError(f"activate_live_output_for needs an rtod_host.pynn Population, got {type(population).__name__}")
    _port_used(database_notify_port_num)
    if population not in state.live_outputs:
        state.live_outputs.append(population)


def activate_live_output_to(population, device, partition_id=None):
    raise NotImplementedError("activate_live_output_to (spikes to an external device population) is not "
                              "implemented by rtod_host.pynn; use activate_live_output_for and a live connection")


def request_stop() -> None:
    """Stop the current run at the next tick (from any thread)."""
    state.stop_requested.set()


def run_forever(sync_time: float = 0.0) -> None:
    """Run in real time until request_stop() (or Ctrl-C)."""
    if sync_time:
        raise NotImplementedError("run_forever(sync_time) is not implemented by rtod_host.pynn")
    state.run_ticks(None)


def run_sync(run_time, sync_time):
    raise NotImplementedError("run_sync is not implemented by rtod_host.pynn")


def continue_simulation():
    raise NotImplementedError("continue_simulation is not implemented by rtod_host.pynn")


def register_database_notification_request(hostname, notify_port, ack_port) -> None:
    """Accepted for compatibility (there is no database to notify about)."""
    _port_used(notify_port)


def add_database_socket_address(database_notify_host, database_notify_port_num, database_ack_port_num) -> None:
    _port_used(database_notify_port_num)


def add_poisson_live_rate_control(poisson_population, control_label_extension="control",
                                  receive_port=None, database_notify_host=None, database_notify_port_num=None,
                                  database_ack_port_num=None) -> None:
    """Let a SpynnakerPoissonControlConnection change the rates of this
    SpikeSourcePoisson population while it runs."""
    from .populations import Population
    from .standardmodels import SpikeSourcePoisson

    if not isinstance(poisson_population, Population) or not isinstance(poisson_population.celltype,
                                                                        SpikeSourcePoisson):
        raise TypeError("add_poisson_live_rate_control needs an rtod_host.pynn SpikeSourcePoisson Population")
    _port_used(database_notify_port_num)
    state.poisson_controls[poisson_population.label] = poisson_population


class SpynnakerLiveSpikesConnection:
    """Receive and send live spikes (sPyNNaker's class, same signatures)."""

    def __init__(self, receive_labels=None, send_labels=None, local_host=None, local_port=NOTIFY_PORT,
                 live_packet_gather_label: str = "LiveSpikeReceiver"):
        if receive_labels is not None and live_packet_gather_label is None:
            raise ConfigurationError("receive labels need a live_packet_gather_label")
        self._receive_labels = list(receive_labels) if receive_labels is not None else None
        self._send_labels = list(send_labels) if send_labels is not None else None
        self._local_host = local_host or "127.0.0.1"
        self._local_port = int(local_port) if local_port is not None else next(_ports)
        self._recv: dict[str, list] = {}
        self._recv_no_time: dict[str, list] = {}
        self._start: dict[str, list] = {}
        self._stop: dict[str, list] = {}
        self._init: dict[str, list] = {}
        for label in (self._receive_labels or []):
            self._add_label(label, receive=True)
        for label in (self._send_labels or []):
            self._add_label(label, receive=False)
        self._closed = False
        self._network = state.setup_count  # the network (setup() call) it was made in
        self._serial = next(_serials)
        self._initialised = False
        self._running = False
        _registry.append(self)

    def _add_label(self, label, receive: bool) -> None:
        if receive:
            self._recv.setdefault(label, [])
            self._recv_no_time.setdefault(label, [])
        for d in (self._start, self._stop, self._init):
            d.setdefault(label, [])

    # ---- sPyNNaker API
    @property
    def local_port(self) -> int:
        return self._local_port

    @property
    def local_ip_address(self) -> str:
        return self._local_host

    def add_send_label(self, label: str) -> None:
        self._send_labels = self._with(self._send_labels, label)
        self._add_label(label, receive=False)

    def add_receive_label(self, label: str) -> None:
        self._receive_labels = self._with(self._receive_labels, label)
        self._add_label(label, receive=True)

    @staticmethod
    def _with(labels, label: str) -> list:
        labels = list(labels or [])
        return labels if label in labels else labels + [label]

    def _labels_of(self, table: dict, label: str, what: str) -> list:
        if label not in table:
            raise ConfigurationError(f"{what}: {label!r} is not one of this connection's labels "
                                     f"({', '.join(repr(x) for x in table) or 'none'})")
        return table[label]

    def add_init_callback(self, label: str, init_callback) -> None:
        self._labels_of(self._init, label, "add_init_callback").append(init_callback)

    def add_receive_callback(self, label: str, live_event_callback, translate_key: bool = True) -> None:
        if self._receive_labels is None:
            raise ConfigurationError("no receive labels defined")
        self._labels_of(self._recv, label, "add_receive_callback").append(live_event_callback)

    def add_receive_no_time_callback(self, label: str, live_event_callback, translate_key: bool = True) -> None:
        if self._receive_labels is None:
            raise ConfigurationError("no receive labels defined")
        self._labels_of(self._recv_no_time, label, "add_receive_no_time_callback").append(live_event_callback)

    def add_start_callback(self, label: str, start_callback) -> None:
        self.add_start_resume_callback(label, start_callback)

    def add_start_resume_callback(self, label: str, start_resume_callback) -> None:
        self._labels_of(self._start, label, "add_start_resume_callback").append(start_resume_callback)

    def add_pause_stop_callback(self, label: str, pause_stop_callback) -> None:
        self._labels_of(self._stop, label, "add_pause_stop_callback").append(pause_stop_callback)

    def send_spike(self, label: str, neuron_id: int, send_full_keys: bool = False) -> None:
        self.send_spikes(label, [neuron_id], send_full_keys)

    def send_spikes(self, label: str, neuron_ids, send_full_keys: bool = False) -> None:
        if self._closed:
            raise ConfigurationError("send_spikes on a closed connection")
        if self._send_labels is None or label not in self._send_labels:
            raise ConfigurationError(f"send_spikes: {label!r} is not one of this connection's send labels "
                                     f"({', '.join(repr(x) for x in self._send_labels or []) or 'none'})")
        state.send(label, list(neuron_ids))

    send_event = send_spike
    send_events = send_spikes

    def close(self) -> None:
        self._closed = True

    # ---- the simulator's side
    def _bind(self, st) -> bool:
        """Bind to the network if it is this connection's: made since the
        network's setup() or named by port in it (then its labels must fit,
        else ConfigurationError), or made earlier with labels that all fit."""
        if self._closed:
            return False
        problems = self._label_problems(st)
        if not problems:
            return True
        if self._network == st.setup_count or self._local_port in st.notify_ports:
            raise ConfigurationError(problems[0])
        return False  # a connection of an earlier network

    def _label_problems(self, st) -> list:
        from .standardmodels import SpikeInjector as Inj

        out = []
        for label, receive in [(x, False) for x in self._send_labels or []] + \
                [(x, True) for x in self._receive_labels or []]:
            try:
                pop = st.population_by_label(label)
            except ConfigurationError as e:
                out.append(f"live connection {'receive' if receive else 'send'} label: {e}")
                continue
            if not receive and not isinstance(pop.celltype, Inj):
                out.append(f"live connection send label {label!r}: that population is not a SpikeInjector "
                           f"({type(pop.celltype).__name__})")
            if receive and pop not in st.live_outputs:
                out.append(f"live connection receive label {label!r}: that population is not activated "
                           f"for live output (activate_live_output_for)")
        return out

    def _on_run_start(self, run_ms, dt: float, threaded: bool) -> None:
        if not self._initialised:
            self._initialised = True
            for label, cbs in self._init.items():
                n = state.population_by_label(label).size
                for cb in cbs:
                    cb(label, n, run_ms, dt)
        self._running = True
        if threaded:
            for label, cbs in self._start.items():
                for cb in cbs:
                    threading.Thread(target=cb, args=(label, self), daemon=True,
                                     name=f"rtod-pynn start_resume {label}").start()

    def _on_run_stop(self) -> None:
        if not self._running:
            return
        self._running = False
        for label, cbs in self._stop.items():
            for cb in cbs:
                threading.Thread(target=cb, args=(label, self), daemon=True,
                                 name=f"rtod-pynn pause_stop {label}").start()

    def _deliver(self, label: str, tick: int, ids: list, dispatcher) -> None:
        cbs = self._recv.get(label)
        nt = self._recv_no_time.get(label)
        if not cbs and not nt:
            return
        for cb in cbs or ():
            if dispatcher is None:
                cb(label, tick, list(ids))
            else:
                dispatcher.call(cb, label, tick, list(ids))
        for cb in nt or ():
            for i in ids:
                if dispatcher is None:
                    cb(label, i, None)
                else:
                    dispatcher.call(cb, label, i, None)


class SpynnakerPoissonControlConnection(SpynnakerLiveSpikesConnection):
    """Live rate control of SpikeSourcePoisson populations (sPyNNaker's
    class, same signature): set_rate / set_rates queue new rates that take
    effect at the next tick; start/resume and pause/stop callbacks as for
    live spikes, with the Poisson population's label."""

    def __init__(self, poisson_labels=None, local_port=NOTIFY_PORT, local_host=None,
                 control_label_extension="_control"):
        super().__init__(receive_labels=None, send_labels=list(poisson_labels or []), local_host=local_host,
                         local_port=local_port)
        self._control_label_extension = control_label_extension

    def add_poisson_label(self, label: str) -> None:
        self.add_send_label(label)

    def set_rate(self, label: str, neuron_id: int, rate: float) -> None:
        self.set_rates(label, [(neuron_id, rate)])

    def set_rates(self, label: str, neuron_id_rates) -> None:
        if self._closed:
            raise ConfigurationError("set_rates on a closed connection")
        if label not in (self._send_labels or []):
            raise ConfigurationError(f"set_rates: {label!r} is not one of this connection's Poisson labels")
        state.send_rates(label, [(int(i), float(r)) for i, r in neuron_id_rates])

    def send_spikes(self, label, neuron_ids, send_full_keys=False):
        raise ConfigurationError("a SpynnakerPoissonControlConnection sends rates (set_rates), not spikes")

    def _label_problems(self, st) -> list:
        out = []
        for label in self._send_labels or []:
            if label not in st.poisson_controls:
                out.append(f"Poisson control label {label!r}: no SpikeSourcePoisson population with that label "
                           f"is under add_poisson_live_rate_control")
        return out


from .unsupported import install  # noqa: E402

# sPyNNaker's hardware devices and protocols: there is no board here
_DEVICES = ("EIEIOType", "ExternalFPGARetinaDevice", "MunichRetinaDevice", "MunichMotorDevice", "ArbitraryFPGADevice",
            "PushBotRetinaViewer", "ExternalDeviceLifControl", "SPIFRetinaDevice", "ICUBRetinaDevice",
            "SPIFOutputDevice", "SPIFInputDevice", "MunichIoSpiNNakerLinkProtocol", "PushBotLaser", "PushBotLED",
            "PushBotMotor", "PushBotSpeaker", "PushBotRetinaResolution", "PushBotLifEthernet",
            "PushBotEthernetLaserDevice", "PushBotEthernetLEDDevice", "PushBotEthernetMotorDevice",
            "PushBotEthernetSpeakerDevice", "PushBotEthernetRetinaDevice", "PushBotLifSpinnakerLink",
            "PushBotSpiNNakerLinkLaserDevice", "PushBotSpiNNakerLinkLEDDevice", "PushBotSpiNNakerLinkMotorDevice",
            "PushBotSpiNNakerLinkSpeakerDevice", "PushBotSpiNNakerLinkRetinaDevice", "SPIFLiveSpikesConnection",
            "EthernetSensorPopulation", "EthernetControlPopulation")
install(globals(), _DEVICES, "external_devices", "SpiNNaker board devices need a board")


__all__ = list(_DEVICES) + [
           "SpikeInjector", "activate_live_output_for", "activate_live_output_to", "SpynnakerLiveSpikesConnection",
           "SpynnakerPoissonControlConnection", "request_stop", "run_forever", "run_sync", "continue_simulation",
           "register_database_notification_request", "add_database_socket_address",
           "add_poisson_live_rate_control"]
