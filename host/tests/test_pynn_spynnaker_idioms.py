"""What sPyNNaker scripts commonly do (PyNN8Examples, the sPyNNaker intro
lab, PyNN's docs examples), on rtod_host.pynn: each idiom with the numbers it
must give (issue 24, "a held-out sPyNNaker-style script runs with its import
line changed")."""
from __future__ import annotations

import numpy as np
import pytest

import rtod_host.pynn as sim


def first_of(trains, i):
    return list(np.asarray(trains[i].magnitude))


def _trains(pop, seg=0):
    return [list(np.asarray(st.magnitude)) for st in pop.get_data("spikes").segments[seg].spiketrains]


def test_setup_run_twice_reset_and_end():
    assert sim.setup(timestep=1.0, min_delay=1.0, max_delay=144.0) == 0
    assert (sim.get_time_step(), sim.get_min_delay(), sim.get_max_delay()) == (1.0, 1.0, 144.0)
    sim.set_number_of_neurons_per_core(sim.IF_curr_exp, 100)
    src = sim.Population(2, sim.SpikeSourceArray(spike_times=[[1, 5, 9], [3.0, 20.0]]), label="src")
    pop = sim.Population(3, sim.IF_curr_exp, {"tau_m": 20.0, "tau_refrac": 2.0}, label="pop")
    pop.initialize(v=-65.0)  # at rest: the response to an input does not depend on when it comes
    # FromListConnector rows (pre, post, weight, delay); delays whole steps
    proj = sim.Projection(src, pop, sim.FromListConnector([(0, 0, 5.0, 1.0), (0, 1, 5.0, 2.0), (1, 2, 4.0, 3)]),
                          receptor_type="excitatory")
    src.record("spikes")
    pop.record(["spikes", "v"])
    sim.run(50)
    sim.run(50)
    assert sim.get_current_time() == 100.0
    assert _trains(src) == [[1.0, 5.0, 9.0], [3.0, 20.0]]
    assert proj.get("weight", format="list") == [(0, 0, 5.0), (0, 1, 5.0), (1, 2, 4.0)]
    assert proj.get(["weight", "delay"], format="list") == [(0, 0, 5.0, 1.0), (0, 1, 5.0, 2.0), (1, 2, 4.0, 3.0)]
    d = proj.get("delay", format="array")
    assert d[0, 0] == 1.0 and d[0, 1] == 2.0 and d[1, 2] == 3.0 and np.isnan(d[1, 0])
    data = pop.get_data()
    trains = data.segments[0].spiketrains
    assert len(trains) == 3
    v = pop.get_data("v").segments[0].filter(name="v")[0]
    assert v.shape == (101, 3) and float(v[0, 0]) == -65.0
    first = [list(np.asarray(t.magnitude)) for t in trains]
    # a spike of the source at t reaches its target at t + delay: the v
    # trace of neuron 1 (delay 2) lags neuron 0's (delay 1) by one step
    v = np.asarray(v)
    assert np.array_equal(v[:99, 0], v[1:100, 1]) and v[:, 0].max() > -60.0
    assert [t + 1.0 for t in first_of(trains, 0)] == first_of(trains, 1)
    sim.reset()
    assert sim.get_current_time() == 0.0
    sim.run(100)
    assert [list(np.asarray(t.magnitude)) for t in pop.get_data().segments[1].spiketrains] == first
    assert len(pop.get_data().segments) == 2
    sim.end()


def test_population_set_initialize_and_parameters_between_runs():
    sim.setup(timestep=1.0)
    pop = sim.Population(3, sim.IF_curr_exp(), label="pop")
    pop.set(i_offset=[0.0, 2.0, 4.0])
    pop.initialize(v=[-65.0, -60.0, -55.0])
    assert list(pop.get("i_offset")) == [0.0, 2.0, 4.0]
    pop.record(["spikes", "v"])
    sim.run(20)
    v = np.asarray(pop.get_data("v").segments[0].filter(name="v")[0])
    assert list(v[0]) == [-65.0, -60.0, -55.0]
    n1 = [len(t) for t in pop.get_data().segments[0].spiketrains]
    assert n1[0] == 0 and n1[2] > n1[1] > 0  # 2 nA x 20 MOhm: -25 > v_thresh -50; 4 nA faster
    pop.set(i_offset=0.0)
    sim.run(50)
    n2 = [len(t) for t in pop.get_data().segments[0].spiketrains]
    assert n2 == n1  # no more spikes once the offset is off (v decays from at most -50)
    sim.end()


def test_spike_source_array_forms():
    sim.setup(timestep=1.0)
    a = sim.Population(1, sim.SpikeSourceArray, {"spike_times": [0, 1, 2]}, label="a")
    b = sim.Population(3, sim.SpikeSourceArray(spike_times=[np.array([1.0, 2.0]), np.array([]), [5.0]]), label="b")
    c = sim.Population(2, sim.SpikeSourceArray(spike_times=[1.0, 3.0]), label="c")  # one list for all
    d = sim.Population(2, sim.SpikeSourceArray(spike_times=[]), label="d")
    for p in (a, b, c, d):
        p.record("spikes")
    sim.run(10)
    assert _trains(a) == [[0.0, 1.0, 2.0]]
    assert _trains(b) == [[1.0, 2.0], [], [5.0]]
    assert _trains(c) == [[1.0, 3.0], [1.0, 3.0]]
    assert _trains(d) == [[], []]
    # new spike times between runs (sPyNNaker reloads them)
    b.set(spike_times=[[12.0], [14.0, 15.0], []])
    sim.run(10)
    assert _trains(b) == [[1.0, 2.0, 12.0], [14.0, 15.0], [5.0]]
    sim.end()


def test_space_structures_and_distance_connectors():
    # sPyNNaker re-exports pyNN.space's structures: scripts write sim.Grid2D(...)
    for name in ("Cuboid", "Grid2D", "Grid3D", "Line", "RandomStructure", "Space", "Sphere", "distance"):
        assert hasattr(sim, name), name
    sim.setup(timestep=1.0)
    grid = sim.Population(16, sim.IF_curr_exp(), structure=sim.Grid2D(aspect_ratio=1.0, dx=1.0, dy=1.0), label="g")
    assert grid.positions.shape == (3, 16)
    assert sim.distance(grid[0], grid[5]) == pytest.approx(2 ** 0.5)
    # nearest neighbours on the grid: d < 1.5 (8-neighbourhood)
    proj = sim.Projection(grid, grid, sim.DistanceDependentProbabilityConnector("d < 1.5", allow_self_connections=False),
                          sim.StaticSynapse(weight=0.1, delay=1.0))
    corner = [c for c in proj.get("weight", format="list") if c[0] == 0]
    assert sorted(c[1] for c in corner) == [1, 4, 5]
    assert len(proj) == 4 * 3 + 8 * 5 + 4 * 8  # corners, edges, inner cells
    sim.run(5)
    sim.end()


def test_spynnaker_calls_without_a_replica_stop_with_their_name():
    sim.setup(timestep=1.0)
    with pytest.raises(NotImplementedError, match="KernelConnector"):
        sim.KernelConnector(shape_pre=(4, 4), shape_post=(4, 4), shape_kernel=(3, 3))
    # PyNN's docs examples pass seed= (PyNN's NativeRNG); a clear message either way
    with pytest.raises(NotImplementedError, match="NativeRNG"):
        sim.NativeRNG(seed=87354762)
    with pytest.raises(NotImplementedError, match="NativeRNG"):
        sim.NativeRNG(1)
    sim.end()


def test_spike_source_poisson_variable():
    sim.setup(timestep=1.0, rng_seed=3)
    ssv = sim.extra_models.SpikeSourcePoissonVariable(
        rates=[[100.0, 0.0, 300.0], [50.0], [200.0, 10.0]], starts=[[0, 200, 500], [100], [0, 300]],
        durations=[[100, 100, 200], [200], [300, 700]])
    v = sim.Population(3, ssv, label="v")
    v.record("spikes")
    sim.run(1000)

    def counts(seg):
        out = []
        for st in v.get_data("spikes").segments[seg].spiketrains:
            t = np.asarray(st.magnitude)
            out.append([int(((t >= a) & (t < b)).sum()) for a, b in ((0, 100), (100, 500), (500, 700), (700, 1000))])
        return out

    c = counts(0)
    # neuron 0: 100 Hz for 100 ms, nothing until 500, 300 Hz for 200 ms, then nothing
    assert c[0][1] == 0 and c[0][3] == 0 and c[0][0] > 0
    # a tick with spikes is recorded once: 1 - e^(-rate dt) of the ticks
    assert abs(c[0][2] - 200 * (1 - np.exp(-0.3))) < 5 * np.sqrt(200 * 0.26 * 0.74)
    # neuron 1: 50 Hz from 100 to 300 ms only
    assert c[1][0] == 0 and c[1][2] == 0 and c[1][3] == 0 and c[1][1] > 0
    # neuron 2: 200 Hz until 300 ms, then 10 Hz to the end
    assert c[2][0] > c[2][3] > 0
    sim.reset()
    sim.run(1000)
    assert counts(1) == c  # reset replays the same stream
    # a bad schedule is an error naming the population, and builds nothing
    n = len(sim.simulator.state.populations)
    with pytest.raises(ValueError, match="'bad'.*increasing"):
        sim.Population(1, sim.extra_models.SpikeSourcePoissonVariable(rates=[[1.0, 2.0]], starts=[[5, 1]]), label="bad")
    assert len(sim.simulator.state.populations) == n
    sim.end()
