"""The one identity of lmpgran: a short hash of a canonical mapping (a scene, a start).

Numbers are canonicalised first (every int and float as a float; bools stay bools), and keys
are sorted, so PlaneShear(pressure=1) and PlaneShear(pressure=1.0) get one packing key, one
default run directory and one study job. A scene's length is not part of its key (a run is
extended, not rerun, when more is asked of it). Packings (lmpgran.simulate.packing), wall starts
(lmpgran.scenes.walls), run directories (lmpgran.commands.simulate) and study jobs (lmpgran.study)
all hash through :func:`key`.
"""
from __future__ import annotations

import hashlib
import json
import numbers


def canonical(value):
    """``value`` with every number as a float and every sequence as a list."""
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    return value


def key(data: dict, length: int = 16) -> str:
    """A hex hash of a mapping, the same for every spelling of its numbers."""
    text = json.dumps(canonical(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


#: What sets only how long a scene runs, never what it is: a run can be extended.
RUN_LENGTH_FIELDS = ("target_error", "max_strain", "max_time")


def scene_key(scene, length: int = 16) -> str:
    """The identity of a scene: a hash of everything that defines it (its ``to_dict``) but
    its run length (``strain`` or ``time``: its ``length_field``), precision target and cap, so
    that a longer run of a scene is the same run, extended."""
    excluded = {scene.length_field, *RUN_LENGTH_FIELDS}
    return key({k: v for k, v in scene.to_dict().items() if k not in excluded}, length)
