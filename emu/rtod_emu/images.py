"""The firmware image registry: the images the rig can load, where a Romeo
can run, and the names of images built from a sketch folder.

Below board, native, simavr, sketch and scenario: they all read it, and it
imports none of them (docs/architecture.md, "Packages and layers")."""
from __future__ import annotations

import re

__all__ = ["IMAGES", "ROMEO_CORES", "is_sketch_image"]

#: Firmware images that can be loaded (module ``rtod_emu._<image>``).
IMAGES = ("romeo_ble", "romeo_ble_test", "romeo_multi", "huzzah32", "huzzah32_sta", "huzzah32_auth", "core_probe",
          "core_probe32")
#: Where a Romeo can run: the rig's native core, or its AVR ELF on simavr (rtod_emu.simavr).
ROMEO_CORES = ("native", "simavr")
# the image name of a sketch folder built for a board (rtod_emu.sketch.sketch_image)
_SKETCH_IMAGE = re.compile(r"^sketch_(romeo|huzzah32)_[0-9a-f]{12}$")


def is_sketch_image(image: str) -> bool:
    """True for the image name of a user's sketch folder (rtod_emu.sketch)."""
    return bool(_SKETCH_IMAGE.match(image))
