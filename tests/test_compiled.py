"""geckoopt.compiled: C compiled once per machine, cached by content, and safe fallbacks."""
import ctypes

import pytest

from geckoopt import compiled

SOURCE = "double twice(double x) { return 2.0 * x; }\n"
needs_cc = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GECKOOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("GECKOOPT_JIT", raising=False)
    compiled.shared_library.cache_clear()
    yield tmp_path / "compiled"
    compiled.shared_library.cache_clear()


@needs_cc
def test_compiles_once_and_reuses_the_library(cache):
    path = compiled.shared_library("probe", SOURCE)
    assert path is not None and path.parent == cache and path.exists()
    lib = ctypes.CDLL(str(path))
    lib.twice.restype, lib.twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert lib.twice(1.25) == 2.5
    # a later process (cleared memo) finds the same file and does not compile again
    mtime = path.stat().st_mtime_ns
    compiled.shared_library.cache_clear()
    assert compiled.shared_library("probe", SOURCE) == path and path.stat().st_mtime_ns == mtime
    # another source is another library; no temporary files are left behind
    other = compiled.shared_library("probe", SOURCE.replace("2.0", "3.0"))
    assert other != path and other.exists()
    assert sorted(p.name for p in cache.iterdir()) == sorted([path.name, other.name])


@needs_cc
def test_a_broken_source_warns_and_falls_back(cache):
    with pytest.warns(RuntimeWarning, match="compiling broken"):
        assert compiled.shared_library("broken", "this is not C") is None
    assert not any(cache.iterdir())


def test_compilation_can_be_turned_off(cache, monkeypatch):
    monkeypatch.setenv("GECKOOPT_JIT", "0")
    assert compiled.shared_library("probe", SOURCE) is None
    assert not cache.exists() or not any(cache.iterdir())


def test_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("GECKOOPT_CACHE_DIR", str(tmp_path / "a"))
    assert compiled.cache_dir() == tmp_path / "a" / "compiled"
    monkeypatch.delenv("GECKOOPT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert compiled.cache_dir() == tmp_path / "x" / "geckoopt" / "compiled"


@needs_cc
def test_unusable_cache_folder_uses_a_private_one(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("GECKOOPT_CACHE_DIR", str(blocker))     # <file>/compiled cannot be made
    monkeypatch.delenv("GECKOOPT_JIT", raising=False)
    compiled.shared_library.cache_clear()
    try:
        path = compiled.shared_library("probe", SOURCE)
        assert path is not None and path.exists() and blocker not in path.parents
    finally:
        compiled.shared_library.cache_clear()


def test_an_unloadable_library_falls_back_to_uncompiled_code(monkeypatch, tmp_path):
    """A cached file that does not load (say, a cache folder shared with another kind of
    machine) must not break anything: the fast path warns and uses numpy, a compiled
    Function becomes the interpreted one with the same values."""
    import casadi as ca

    from geckoopt import held_set_newton, solvers
    bogus = tmp_path / "bogus.so"
    bogus.write_bytes(b"not a shared library")
    monkeypatch.setattr(compiled, "shared_library", lambda name, source: bogus)
    held_set_newton.native_library.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="cannot load"):
            assert held_set_newton.native_library() is None
        assert not held_set_newton.KKTEvaluator().native
    finally:
        held_set_newton.native_library.cache_clear()
    x = ca.SX.sym("x")
    f = solvers.maybe_jit_function("probe_square", [x], [x * x], jit=True)
    assert float(f(3.0)) == 9.0
