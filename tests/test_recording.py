"""The recording type and its HDF5 round trip."""
import numpy as np
import pytest

from geckoopt.recording import Recording, read_recordings, write_recordings


def make(n=7, seed=0):
    r = np.random.default_rng(seed)
    pos = r.normal(size=(n, 6, 2))
    pos[2, 3] = np.nan
    return Recording(time=np.arange(n) * 0.1, positions=pos, alpha=r.normal(size=(n, 6)),
                     eps=r.normal(size=n), fix=r.integers(0, 2, (n, 4)), source="x.csv",
                     q1=80.0, q2=-0.3, c1=1.0, meta={"k": 1}, extras={"corners": (r.normal(size=(n, 6, 4, 2)), "px")})


def test_h5_round_trip_identical(tmp_path):
    rec = make()
    write_recordings(tmp_path / "r.h5", {"a": rec, "b": make(3, 1)}, attrs={"command": "test"})
    back = read_recordings(tmp_path / "r.h5")
    assert list(back) == ["a", "b"]
    a = back["a"]
    for name in ("time", "positions", "alpha", "eps", "fix", "pressure_ref", "target"):
        np.testing.assert_array_equal(getattr(a, name), getattr(rec, name))
    np.testing.assert_array_equal(a.extras["corners"][0], rec.extras["corners"][0])
    assert (a.q1, a.q2, a.source, a.meta, a.length_unit) == (80.0, -0.3, "x.csv", {"k": 1}, "px")


def test_interrupted_write_leaves_no_file(tmp_path):
    class Boom(Exception):
        pass

    class Bad(Recording):
        def to_group(self, group):
            super().to_group(group)
            raise Boom

    with pytest.raises(Boom):
        write_recordings(tmp_path / "r.h5", {"a": make(), "b": Bad(**{k: getattr(make(), k) for k in ("time",)})})
    assert list(tmp_path.iterdir()) == []


def test_shape_errors():
    with pytest.raises(ValueError, match="positions"):
        Recording(time=[0, 1], positions=np.zeros((3, 6, 2)))


def test_written_file_has_the_usual_mode(tmp_path):
    import os
    write_recordings(tmp_path / "r.h5", {"a": make()})
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "r.h5").stat().st_mode & 0o777 == 0o666 & ~mask
