"""C code compiled once per machine and kept in a cache folder.

CasADi's own JIT compiles a Function anew in every process (~2-5 s for the larger
Functions of geckoopt), more than a CLI call or a sweep worker saves with it.  Here a C
source (CasADi's generated code, plus hand-written drivers such as held_set_newton.c) is
compiled to a shared library named after the hash of the source, the compiler and its
flags, and reused by every later process.

Cache folder: ``$GECKOOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/geckoopt``, else
``~/.cache/geckoopt`` (subfolder ``compiled``); a folder that cannot be written falls back to
a private temporary folder (then the library is compiled once per process).  Compiler:
``$CC``, else the first of gcc, cc, clang on the PATH.  ``GECKOOPT_JIT=0`` turns all
compilation off (solvers.jit_default); callers then use their interpreted or numpy code,
which gives the same results, slower.  Writes are atomic (compile to a temporary name, then
rename), so processes started together may both compile but never load a half-written file.
"""
from __future__ import annotations

import functools
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from .solvers import jit_default

__all__ = ["cache_dir", "find_compiler", "shared_library", "casadi_source"]

FLAGS = ("-O2", "-shared", "-fPIC")


def cache_dir() -> Path:
    """The folder of compiled libraries (created on first use)."""
    root = os.environ.get("GECKOOPT_CACHE_DIR")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = os.path.join(xdg, "geckoopt") if xdg else os.path.join(os.path.expanduser("~"), ".cache", "geckoopt")
    return Path(root) / "compiled"


def find_compiler() -> str | None:
    """A C compiler: $CC or the first of gcc, cc, clang found on the PATH; None if none."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc) or cc
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


@functools.lru_cache(maxsize=None)
def _private_dir() -> Path:
    import atexit
    d = tempfile.mkdtemp(prefix="geckoopt-compiled-")
    atexit.register(shutil.rmtree, d, True)
    return Path(d)


def casadi_source(*functions: ca.Function) -> str:
    """CasADi's generated C code of ``functions`` (no header, double / long long)."""
    cg = ca.CodeGenerator("geckoopt_generated.c", {"with_header": False, "casadi_real": "double",
                                                   "casadi_int": "long long int"})
    for f in functions:
        cg.add(f)
    return cg.dump()


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=d, delete=True)
        probe.close()
        return True
    except OSError:
        return False


@functools.lru_cache(maxsize=None)
def shared_library(name: str, source: str) -> Path | None:
    """The shared library of the C ``source``, from the cache or compiled now; None when
    compilation is off (GECKOOPT_JIT=0), no compiler is found or compilation fails (with a
    warning naming the compiler's message)."""
    if not jit_default():
        return None
    cc = find_compiler()
    if cc is None:
        return None
    key = hashlib.sha256("\0".join([source, os.path.basename(cc), *FLAGS, sys.platform, platform.machine(),
                                    ca.__version__]).encode()).hexdigest()[:16]
    d = cache_dir()
    if not _writable(d):
        d = _private_dir()
    path = d / f"{name}-{key}.so"
    if path.exists():
        return path
    fd, src = tempfile.mkstemp(prefix=f".{name}-", suffix=".c", dir=d)
    tmp = src[:-2] + ".so"
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        proc = subprocess.run([cc, *FLAGS, src, "-o", tmp, "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            warnings.warn(f"geckoopt: compiling {name} with {cc} failed, using the slower "
                          f"uncompiled code: {proc.stderr.strip()[:500]}", RuntimeWarning, stacklevel=2)
            return None
        os.replace(tmp, path)
        return path
    except OSError as exc:
        warnings.warn(f"geckoopt: compiling {name} failed ({exc}), using the slower uncompiled code",
                      RuntimeWarning, stacklevel=2)
        return None
    finally:
        for f in (src, tmp):
            if os.path.exists(f):
                os.remove(f)
