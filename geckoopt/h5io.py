"""HDF5 helpers: atomic writes (temp file, then rename) and attributes with units."""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import h5py
import numpy as np


@contextlib.contextmanager
def atomic_h5(path, mode: str = "w"):
    """Open an HDF5 file for writing that appears at ``path`` only when complete.

    The data go to a temporary file in the same folder, which is flushed,
    fsynced and renamed over ``path`` on success, and removed on any error
    (an interrupted write leaves no file).  mode 'a' starts from a copy of an
    existing file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        if mode == "a" and path.exists():
            import shutil
            shutil.copyfile(path, tmp)
            f = h5py.File(tmp, "a")
        else:
            f = h5py.File(tmp, "w")
        with f:
            yield f
            f.flush()
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def set_attrs(obj, attrs: dict) -> None:
    """Store attributes; dicts and other non-array values are stored as JSON text."""
    for key, val in attrs.items():
        if val is None:
            continue
        if isinstance(val, (dict, list, tuple)) and not _is_numeric_seq(val):
            obj.attrs[key] = json.dumps(val)
        else:
            obj.attrs[key] = val


def _is_numeric_seq(val) -> bool:
    try:
        return np.asarray(val).dtype.kind in "biuf"
    except Exception:
        return False


def write_dataset(group, name: str, data, unit: str | None = None, **attrs):
    """Create dataset ``name`` with a ``unit`` attribute (and others)."""
    ds = group.create_dataset(name, data=np.asarray(data))
    if unit is not None:
        ds.attrs["unit"] = unit
    set_attrs(ds, attrs)
    return ds
