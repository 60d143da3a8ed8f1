"""Neo data as the numpy arrays sPyNNaker 7's `neo_convertor` gives (the
"sPyNNaker 4 format" older scripts use): spikes as rows (neuron id, time ms)
ordered by neuron, signals as rows (neuron id, time ms, value) ordered by
neuron then time. Written for rtod_host.pynn; works on any neo Block that
PyNN's get_data() returns."""
from __future__ import annotations

import numpy as np
import quantities as pq

__all__ = ["convert_analog_signal", "convert_data", "convert_data_list", "convert_v_list", "convert_gsyn_exc_list",
           "convert_gsyn_inh_list", "convert_gsyn", "convert_spiketrains", "convert_spikes", "count_spiketrains",
           "count_spikes"]


def _channel_ids(signal) -> np.ndarray:
    ann = getattr(signal, "array_annotations", {}) or {}
    ids = ann.get("channel_index")
    if ids is None:
        ids = np.arange(signal.shape[1])
    return np.asarray(ids)


def convert_analog_signal(signal_array, time_unit=pq.ms) -> np.ndarray:
    """An AnalogSignal (samples x neurons) -> rows (id, time, value), by id then time."""
    ids = _channel_ids(signal_array)
    times = np.asarray(signal_array.times.rescale(time_unit).magnitude, dtype=np.float64)
    values = np.asarray(signal_array.magnitude, dtype=np.float64)
    n_t, n_c = values.shape
    out = np.empty((n_t * n_c, 3))
    out[:, 0] = np.repeat(ids, n_t)
    out[:, 1] = np.tile(times, n_c)
    out[:, 2] = values.T.reshape(-1)
    return out


def _segment(data, run: int):
    if len(data.segments) <= run:
        raise ValueError(f"Data only contains {len(data.segments)} segments so unable to run {run}. "
                         "Note run is the zero based index.")
    return data.segments[run]


def convert_data(data, name: str, run: int = 0) -> np.ndarray:
    """Signal `name` of run `run` (a zero-based segment index) as rows (id, time, value)."""
    seg = _segment(data, run)
    if name == "spikes":
        return convert_spiketrains(seg.spiketrains)
    sig = seg.filter(name=name)
    if not sig:
        raise ValueError(f"data has no signal {name!r} in run {run}")
    return convert_analog_signal(sig[0])


def convert_data_list(data, name: str, runs=None) -> list:
    """convert_data for each run (all runs if None)."""
    runs = range(len(data.segments)) if runs is None else runs
    return [convert_data(data, name, r) for r in runs]


def convert_v_list(data, runs=None) -> list:
    return convert_data_list(data, "v", runs)


def convert_gsyn_exc_list(data, runs=None) -> list:
    return convert_data_list(data, "gsyn_exc", runs)


def convert_gsyn_inh_list(data, runs=None) -> list:
    return convert_data_list(data, "gsyn_inh", runs)


def convert_gsyn(gsyn_exc, gsyn_inh) -> np.ndarray:
    """Two Blocks with gsyn_exc / gsyn_inh (run 0) -> rows (id, time, exc, inh)."""
    e = convert_data(gsyn_exc, "gsyn_exc")
    i = convert_data(gsyn_inh, "gsyn_inh")
    if e.shape != i.shape or not np.array_equal(e[:, :2], i[:, :2]):
        raise ValueError("gsyn_exc and gsyn_inh do not have the same neurons and times")
    return np.column_stack([e, i[:, 2]])


def convert_spiketrains(spiketrains) -> np.ndarray:
    """SpikeTrains -> rows (neuron id, time ms), ordered by neuron."""
    rows = []
    for k, st in enumerate(spiketrains):
        nid = st.annotations.get("source_index", k)
        t = np.asarray(st.rescale(pq.ms).magnitude, dtype=np.float64)
        rows.append(np.column_stack([np.full(t.size, nid, dtype=np.float64), t]))
    if not rows:
        return np.zeros((0, 2))
    out = np.concatenate(rows)
    return out[np.argsort(out[:, 0], kind="stable")]


def convert_spikes(neo, run: int = 0) -> np.ndarray:
    """The spikes of run `run` (zero-based) as rows (neuron id, time ms)."""
    return convert_spiketrains(_segment(neo, run).spiketrains)


def count_spiketrains(spiketrains) -> int:
    return int(sum(len(st) for st in spiketrains))


def count_spikes(neo) -> int:
    """Number of spikes in the first segment."""
    return count_spiketrains(neo.segments[0].spiketrains)
