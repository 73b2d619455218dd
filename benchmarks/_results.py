"""Write one benchmark's section of benchmarks/RESULTS.md (other sections are kept)."""
from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"
HEADER = "# Benchmark results\n\nEach section is written by the benchmark named in it; figures are medians measured in one run.\n"


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import casadi
    import numpy
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"CasADi {casadi.__version__}, NumPy {numpy.__version__}, {platform.system()} {platform.release()}")


def write_section(name: str, body: str, command: str | None = None) -> None:
    """Replace (or append) the section ``name`` of RESULTS.md with ``body``."""
    command = command or "python " + " ".join(sys.argv)
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=RESULTS.parent).stdout.strip()
    except OSError:
        rev = "?"
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    block = (f"<!-- begin {name} -->\n## {name}\n\n- command: `{command}`\n- machine: {machine()}\n"
             f"- date: {stamp}, commit {rev}\n\n{body.strip()}\n<!-- end {name} -->\n")
    text = RESULTS.read_text() if RESULTS.exists() else HEADER
    pat = re.compile(rf"<!-- begin {re.escape(name)} -->.*?<!-- end {re.escape(name)} -->\n", re.S)
    text = pat.sub(lambda m: block, text) if pat.search(text) else text.rstrip("\n") + "\n\n" + block
    tmp = RESULTS.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(RESULTS)
