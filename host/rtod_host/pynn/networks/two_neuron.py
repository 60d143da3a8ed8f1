"""The paper's host script: a live spike injector -> one IF_curr_exp neuron,
ToF from the robot rate-coded into injected spikes, every output spike sent
back to the robot. Written for sPyNNaker; without a board it runs on the
rig's replica. On a SpiNNaker board change only the import line:

    import pyNN.spiNNaker as sim

As a program it is the whole host (real time, UDP to the robot):

    rtod emu &                                     # the emulated robot at 127.0.0.2:8888
    python examples/two_neuron.py --robot 127.0.0.2:8888 --bind 127.0.0.1:8889 --duration 10

As a network for the rig (`rtod host --backend pynn-rtod --network ...`,
`rtod snn response --backend pynn-rtod --network ...`, a scenario's
host.network) only the network part runs: the rig's encoder feeds the
population labelled "injector" and the rig sends the spikes of the
population activated for live output to the robot (rtod_host.pynn.hosted).
This file is also the rig's default network (default_network.toml holds what
it describes to). The same file is examples/two_neuron.py.
"""
import json
import threading
import time

import rtod_host.pynn as sim  # on a SpiNNaker board: import pyNN.spiNNaker as sim

# system.md: cm 1, tau_m 100, tau_refrac 0, tau_syn 5, v_rest = v_reset = -65, v_thresh -59.5, i_offset 0
CELL = dict(cm=1.0, tau_m=100.0, tau_refrac=0.0, tau_syn_E=5.0, tau_syn_I=5.0,
            v_rest=-65.0, v_reset=-65.0, v_thresh=-59.5, i_offset=0.0)
WEIGHT_NA = 1.0
DELAY_MS = 1.0

sim.setup(timestep=1.0)
live = sim.external_devices.SpynnakerLiveSpikesConnection(
    receive_labels=["output"], send_labels=["injector"], local_port=None)
injector = sim.Population(1, sim.external_devices.SpikeInjector(database_notify_port_num=live.local_port),
                          label="injector")
output = sim.Population(1, sim.IF_curr_exp(**CELL), label="output")
sim.Projection(injector, output, sim.OneToOneConnector(),
               synapse_type=sim.StaticSynapse(weight=WEIGHT_NA, delay=DELAY_MS), receptor_type="excitatory")
sim.external_devices.activate_live_output_for(output, database_notify_port_num=live.local_port)

robot = None  # the robot's UDP link, when this file runs as the host program
synth_tof = None  # --synth-tof: sent at start and again when the robot is first heard
sent = []  # (board time, neuron) of every output spike sent to the robot
stopped = threading.Event()


def on_output_spikes(label, time_ms, neuron_ids):
    """Live output: every spike goes to the robot at once."""
    for n in neuron_ids:
        sent.append((int(time_ms), int(n)))
        if robot is not None:
            robot.send_spike(time_ms, n)


def feed_injector(connection):
    """ToF -> ISI = (tof/5883)^2 + 0.001 s -> one injected spike per ISI,
    checked every millisecond (rtod_host.encoder.Injector does the integer
    arithmetic). Runs until the simulation stops."""
    from rtod_host.encoder import Injector
    from rtod_link.protocol import MsgType

    rate_coder = Injector(start_ms=0)
    heard = False
    t0 = time.monotonic()
    while not stopped.is_set():
        now_ms = int((time.monotonic() - t0) * 1000.0)
        robot.service(now_ms)   # the link's session and its heartbeats (the robot's fail-safe)
        for m in robot.poll():
            if not heard and synth_tof is not None:
                robot.send_synth_fixed(synth_tof)  # UDP has no acknowledgement: once more
            heard = True
            if m.type == MsgType.TOF:
                rate_coder.set_tof(m.values[0])
                feed_injector.tof_received += 1
        if rate_coder.tick(now_ms):
            connection.send_spike("injector", 0)
            feed_injector.injected += 1
        time.sleep(max(0.0, (now_ms + 1) / 1000.0 - (time.monotonic() - t0)))


feed_injector.tof_received = 0
feed_injector.injected = 0


def on_start(label, connection):
    if robot is not None:
        threading.Thread(target=feed_injector, args=(connection,), daemon=True).start()


def on_stop(label, connection):
    stopped.set()


live.add_receive_callback("output", on_output_spikes)
live.add_start_resume_callback("injector", on_start)
live.add_pause_stop_callback("injector", on_stop)


if __name__ == "__main__":
    import argparse

    from rtod_host.config import parse_addr
    from rtod_host.link import RobotLink, UdpTransport

    ap = argparse.ArgumentParser(description="the paper's host: ToF in, two-neuron SNN, spikes out (real time)")
    ap.add_argument("--robot", default="192.168.4.1:8888", help="robot (bridge) IP:PORT")
    ap.add_argument("--bind", default="0.0.0.0:8889", help="local IP:PORT to listen on")
    ap.add_argument("--duration", type=float, default=60.0, help="seconds to run")
    ap.add_argument("--synth-tof", type=int, metavar="US",
                    help="test-build robot: ask it for this synthetic ToF (as the paper's bench tests did)")
    ap.add_argument("--json", action="store_true", help="print a JSON summary at the end")
    args = ap.parse_args()
    robot = RobotLink(UdpTransport(parse_addr(args.bind, "--bind", allow_zero_port=True)),
                      parse_addr(args.robot, "--robot"))
    synth_tof = args.synth_tof
    if synth_tof is not None:
        robot.send_synth_fixed(synth_tof)
    injector.record("spikes")
    output.record("spikes")
    sim.run(args.duration * 1000.0)
    stopped.set()
    inj = [float(t) for t in injector.get_data("spikes").segments[0].spiketrains[0].magnitude]
    out = [float(t) for t in output.get_data("spikes").segments[0].spiketrains[0].magnitude]
    sim.end()
    summary = {"tof_received": feed_injector.tof_received, "injected": feed_injector.injected,
               "injector_spikes_ms": inj, "output_spikes_ms": out, "sent": sent}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"ToF received {summary['tof_received']}, injected {summary['injected']}, "
              f"output spikes {len(out)} (sent {len(sent)})")
