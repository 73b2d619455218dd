"""One recording of the robot (from the lab's logger, the camera or the simulation) and
its HDF5 schema.

A recording is a time series of N samples.  Missing values are NaN, never dropped.

HDF5 schema (one group per recording; a file may hold many groups):

=================  ==========  ======  ==================================================
dataset            shape       unit    meaning
=================  ==========  ======  ==================================================
``time``           (N,)        s       sample time
``fix``            (N, 4)      1       fixation of feet FL, FR, RL, RR (1 fixed; NaN unknown)
``pressure_ref``   (N, 6)      bar     pressure references of channels 0..5
``positions``      (N, 6, 2)   unit    shifted tag positions of markers 0..5, equation (3)
``alpha``          (N, 6)      deg     actuator angles 0..5 from the tags, equations (5)-(6)
``eps``            (N,)        deg     heading from the tags, equation (7)
``target``         (N, 2)      unit    position of the target tag (id 6), NaN when none
=================  ==========  ======  ==================================================

``unit`` is the group attribute ``length_unit`` ('px' for camera data, 'cm' for
simulation).  Group attributes also hold ``source`` (file), ``robot``, ``q1``,
``q2``, ``c1`` (NaN when unknown), ``cm_per_px`` and free-form ``meta`` (JSON).
Further datasets (``extras``) are kept as they are, with their ``unit`` attribute.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from .h5io import atomic_h5, set_attrs
from .robot import CM_PER_PX

SCHEMA_VERSION = 1

_FIELDS = {  # name -> (trailing shape, unit or None for the length unit)
    "time": ((), "s"),
    "fix": ((4,), "1"),
    "pressure_ref": ((6,), "bar"),
    "positions": ((6, 2), None),
    "alpha": ((6,), "deg"),
    "eps": ((), "deg"),
    "target": ((2,), None),
}


def _nan(n, shape):
    return np.full((n, *shape), np.nan)


@dataclass
class Recording:
    """A recording of N samples; see the module docstring for fields and units."""

    time: np.ndarray
    positions: np.ndarray | None = None
    alpha: np.ndarray | None = None
    eps: np.ndarray | None = None
    fix: np.ndarray | None = None
    pressure_ref: np.ndarray | None = None
    target: np.ndarray | None = None
    length_unit: str = "px"
    source: str = ""
    robot: str = "vS11"
    q1: float = float("nan")
    q2: float = float("nan")
    c1: float = float("nan")
    cm_per_px: float = CM_PER_PX
    meta: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    """name -> (array with first axis N, unit)"""

    def __post_init__(self):
        self.time = np.asarray(self.time, dtype=float).reshape(-1)
        n = self.time.shape[0]
        for name, (shape, _) in _FIELDS.items():
            if name == "time":
                continue
            val = getattr(self, name)
            val = _nan(n, shape) if val is None else np.asarray(val, dtype=float)
            if val.shape != (n, *shape):
                raise ValueError(f"recording field {name!r} must have shape {(n, *shape)}, got {val.shape}")
            setattr(self, name, val)

    def __len__(self) -> int:
        return self.time.shape[0]

    @property
    def params(self) -> dict:
        return dict(q1=self.q1, q2=self.q2, c1=self.c1, robot=self.robot)

    def unit_of(self, name: str) -> str:
        unit = _FIELDS[name][1]
        return self.length_unit if unit is None else unit

    def select(self, index) -> "Recording":
        """A recording of the samples ``index`` (slice, mask or indices)."""
        kw = {name: getattr(self, name)[index] for name in _FIELDS}
        extras = {k: (np.asarray(v)[index], u) for k, (v, u) in self.extras.items()}
        return Recording(**kw, length_unit=self.length_unit, source=self.source, robot=self.robot,
                         q1=self.q1, q2=self.q2, c1=self.c1, cm_per_px=self.cm_per_px,
                         meta=dict(self.meta), extras=extras)

    # ------------------------------------------------------------------ HDF5
    def to_group(self, group: h5py.Group) -> None:
        """Write into an open HDF5 group."""
        for name in _FIELDS:
            ds = group.create_dataset(name, data=getattr(self, name))
            ds.attrs["unit"] = self.unit_of(name)
        for name, (arr, unit) in self.extras.items():
            ds = group.create_dataset(name, data=np.asarray(arr))
            ds.attrs["unit"] = unit
        set_attrs(group, dict(schema="geckoopt.recording", schema_version=SCHEMA_VERSION,
                              length_unit=self.length_unit, source=str(self.source), robot=self.robot,
                              q1=float(self.q1), q2=float(self.q2), c1=float(self.c1),
                              cm_per_px=float(self.cm_per_px), meta=json.dumps(self.meta)))

    @classmethod
    def from_group(cls, group: h5py.Group) -> "Recording":
        a = group.attrs
        if a.get("schema") != "geckoopt.recording":
            raise ValueError(f"{group.file.filename}:{group.name} is not a geckoopt recording group")
        kw = {name: group[name][()] for name in _FIELDS}
        extras = {k: (group[k][()], str(group[k].attrs.get("unit", ""))) for k in group
                  if k not in _FIELDS and isinstance(group[k], h5py.Dataset)}
        return cls(**kw, length_unit=str(a["length_unit"]), source=str(a["source"]),
                   robot=str(a["robot"]), q1=float(a["q1"]), q2=float(a["q2"]), c1=float(a["c1"]),
                   cm_per_px=float(a["cm_per_px"]), meta=json.loads(a.get("meta", "{}")),
                   extras=extras)


def write_recordings(path, recordings: dict[str, Recording], attrs: dict | None = None) -> None:
    """Write recordings (name -> Recording) to ``path`` atomically, one group each."""
    with atomic_h5(path) as f:
        set_attrs(f, attrs or {})
        for name, rec in recordings.items():
            rec.to_group(f.create_group(name))


def read_recordings(path) -> dict[str, Recording]:
    """All recording groups of an HDF5 file, name -> Recording (groups in file order)."""
    path = Path(path)
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Group) and obj.attrs.get("schema") == "geckoopt.recording":
                out[name] = Recording.from_group(obj)
        f.visititems(visit)
    if not out:
        raise ValueError(f"{path}: no geckoopt recording in this file")
    return out
