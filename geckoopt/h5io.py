"""HDF5 helpers: atomic writes (temp file, then rename) and attributes with units.

``atomic_path`` is the one write-then-rename mechanism; ``atomic_h5`` (HDF5) and
``atomic_write_text`` (JSON and other text) are built on it."""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import h5py
import numpy as np


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path beside ``path`` to write to; on success it is fsynced and
    renamed over ``path``, on any error removed (an interrupted write leaves no file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_h5(path, mode: str = "w"):
    """Open an HDF5 file for writing that appears at ``path`` only when complete
    (``atomic_path``).  mode 'a' starts from a copy of an existing file."""
    with atomic_path(path) as tmp:
        if mode == "a" and Path(path).exists():
            import shutil
            shutil.copyfile(path, tmp)
            f = h5py.File(tmp, "a")
        else:
            f = h5py.File(tmp, "w")
        with f:
            yield f
            f.flush()


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (``atomic_path``)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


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
