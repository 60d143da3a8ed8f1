"""Output files that are complete or absent, never partial.

`atomic_path(path)` gives the writer a temporary name in the same folder
(same suffix, so writers that go by the suffix still do); when the block
ends normally the file is renamed to `path` in one step (os.replace), and
on any exception, KeyboardInterrupt included, the temporary file is
removed and `path` is left as it was. So an interrupt or an error during a
write leaves either the whole new file or none.

    with atomic_path(out / "events.tsv") as tmp:
        trace.write_tsv(tmp)
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

TMP_TAG = ".partial"


def temp_name(path: Path) -> Path:
    """Where a write of `path` goes before its rename: hidden, same suffix."""
    return path.with_name(f".{path.stem}{TMP_TAG}-{os.getpid()}{path.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    p = Path(path)
    tmp = temp_name(p)
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


class OutputWriter:
    """Writes a set of output files one by one, each atomically, and knows
    which are complete: `done` (name -> path) for the message an
    interrupted or failed run gives."""

    def __init__(self):
        self.done: dict[str, str] = {}
        self.current: str | None = None

    @contextlib.contextmanager
    def file(self, name: str, path: str | os.PathLike) -> Iterator[Path]:
        self.current = str(path)
        with atomic_path(path) as tmp:
            yield tmp
        self.done[name] = str(path)
        self.current = None
