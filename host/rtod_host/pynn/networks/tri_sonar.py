"""The paper's network replicated per sensor (its future work): one live
spike injector neuron and one IF_curr_exp output neuron per sonar of the
three-sonar robot (emu/rtod_emu/robots/tri_sonar.toml), each pair connected one to one
by the paper's synapse (excitatory, 1.0 nA, 1 ms), the paper's cell
parameters. Neuron i of both populations is sonar i: 0 centre, 1 left,
2 right (docs/protocol.md "Several sonars"), so an output spike's neuron
id is the sonar that saw the obstacle, and the robot turns away from it.
Written for sPyNNaker; without a board it runs on the rig's replica. On a
SpiNNaker board change only the import line:

    import pyNN.spiNNaker as sim

As a network for the rig (a robot file's host.network, `rtod host --backend
pynn-rtod --network ...`) only the network part runs: the rig's encoder
feeds injector neuron i with sonar i's rate code (rtod_host.encoder
SonarInjectors) and sends each output spike to the robot with its neuron id
(rtod_host.pynn.hosted).
"""
import rtod_host.pynn as sim  # on a SpiNNaker board: import pyNN.spiNNaker as sim

SONARS = 3   # 0 centre, 1 left, 2 right
# system.md: cm 1, tau_m 100, tau_refrac 0, tau_syn 5, v_rest = v_reset = -65, v_thresh -59.5, i_offset 0
CELL = dict(cm=1.0, tau_m=100.0, tau_refrac=0.0, tau_syn_E=5.0, tau_syn_I=5.0,
            v_rest=-65.0, v_reset=-65.0, v_thresh=-59.5, i_offset=0.0)
WEIGHT_NA = 1.0
DELAY_MS = 1.0

sim.setup(timestep=1.0)
live = sim.external_devices.SpynnakerLiveSpikesConnection(
    receive_labels=["output"], send_labels=["injector"], local_port=None)
injector = sim.Population(SONARS, sim.external_devices.SpikeInjector(database_notify_port_num=live.local_port),
                          label="injector")
output = sim.Population(SONARS, sim.IF_curr_exp(**CELL), label="output")
sim.Projection(injector, output, sim.OneToOneConnector(),
               synapse_type=sim.StaticSynapse(weight=WEIGHT_NA, delay=DELAY_MS), receptor_type="excitatory")
sim.external_devices.activate_live_output_for(output, database_notify_port_num=live.local_port)

