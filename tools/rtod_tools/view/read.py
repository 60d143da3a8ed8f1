"""Reading a recording back with rerun's dataframe API (the tests check a
recording against its run this way; `rtod view --check` lists it)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .record import TIMELINE


def load(path: str | Path):
    """The recording at `path` as a rerun.chunk.ChunkStore (the whole file
    in memory: a run's recording is a few MB)."""
    from ..arrow import without_pandas

    without_pandas()
    from rerun.chunk import RrdReader

    return RrdReader(path).stream().collect()


def column(store, entity: str, component: str) -> tuple[np.ndarray, list]:
    """The rows of one entity's component on rig_time: (t_ns, values), each
    value the row's list of instances (rows without it left out)."""
    entity = entity if entity.startswith("/") else "/" + entity
    table = store.reader(TIMELINE, contents=entity).to_arrow_table()
    name = f"{entity}:{component}"
    if name not in table.column_names:
        return np.zeros(0, dtype=np.int64), []
    vals = table.column(name).to_pylist()
    t = table.column(TIMELINE).cast("int64").to_numpy()
    keep = [i for i, v in enumerate(vals) if v is not None]
    return t[keep], [vals[i] for i in keep]
