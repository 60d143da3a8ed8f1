"""The paper's future work: one network per range sensor, here two
ultrasonic sensors (left and right). Each sensor's rate-coded ToF drives its
own copy of the paper's two-neuron network; the outputs are separate
populations activated for live output, so a spike says which side saw the
obstacle (output id 0 = left, 1 = right).

    rtod snn response --backend pynn-rtod --network examples/two_sensors.py --isi-ms 100,200
        # left sensor at ISI 100 ms (close: fires), right at 200 ms (far: silent)

With the rig's robot (one sensor for now) the host stack feeds injector
neuron 0, the left sensor; the right one waits for a second sensor on the
robot. On a SpiNNaker board change only the import line.
"""
import rtod_host.pynn as sim  # on a SpiNNaker board: import pyNN.spiNNaker as sim

SENSORS = ("left", "right")
CELL = dict(cm=1.0, tau_m=100.0, tau_refrac=0.0, tau_syn_E=5.0, tau_syn_I=5.0,
            v_rest=-65.0, v_reset=-65.0, v_thresh=-59.5, i_offset=0.0)

sim.setup(timestep=1.0)
live = sim.external_devices.SpynnakerLiveSpikesConnection(
    receive_labels=[f"output_{s}" for s in SENSORS], send_labels=["injector"], local_port=None)
# one injector neuron per sensor
injector = sim.Population(len(SENSORS), sim.external_devices.SpikeInjector(database_notify_port_num=live.local_port),
                          label="injector")
outputs = []
for i, side in enumerate(SENSORS):
    out = sim.Population(1, sim.IF_curr_exp(**CELL), label=f"output_{side}")
    # the sensor's own copy of the paper's network: its injector neuron -> its output neuron
    sim.Projection(injector[i:i + 1], out, sim.OneToOneConnector(),
                   synapse_type=sim.StaticSynapse(weight=1.0, delay=1.0), receptor_type="excitatory")
    sim.external_devices.activate_live_output_for(out, database_notify_port_num=live.local_port)
    outputs.append(out)

seen = {s: 0 for s in SENSORS}


def on_spikes(label, time_ms, neuron_ids):
    seen[label[len("output_"):]] += len(neuron_ids)


for side in SENSORS:
    live.add_receive_callback(f"output_{side}", on_spikes)
