"""The ``geckoopt`` command line.  Each command group lives in its own module
(``geckoopt/cli/<name>.py`` defining ``cli``) and is imported only when used,
so ``geckoopt --help`` stays fast."""
from __future__ import annotations

import importlib
import importlib.util

import click

from .. import __version__

# command -> module; a module not present in this install is simply not listed
COMMANDS = {
    "demo": "geckoopt.cli.demo",
    "draw": "geckoopt.cli.draw",
    "simulate": "geckoopt.cli.simulate",
    "detect": "geckoopt.cli.detect",
    "import": "geckoopt.cli.import_logs",
    "correct": "geckoopt.cli.correct",
    "gaitlaw": "geckoopt.cli.gaitlaw",
    "control": "geckoopt.cli.control",
    "calibrate": "geckoopt.cli.calibrate",
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(n for n, m in COMMANDS.items() if importlib.util.find_spec(m) is not None)

    def get_command(self, ctx, name):
        mod = COMMANDS.get(name)
        if mod is None or importlib.util.find_spec(mod) is None:
            return None
        return importlib.import_module(mod).cli


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="geckoopt")
def main():
    """geckoopt: GeckoBot models as fast, reliable optimisation.

    Angles are in degrees, lengths in cm (px for camera data).
    """


def float_list(n: int | None = None, name: str = "value"):
    """A click callback parsing 'a,b,c' into a list of floats (exactly n if given)."""
    def parse(ctx, param, value):
        if value is None:
            return None
        try:
            vals = [float(v) for v in str(value).split(",") if v.strip() != ""]
        except ValueError:
            raise click.BadParameter(f"expected comma-separated numbers, got {value!r}") from None
        if n is not None and len(vals) != n:
            raise click.BadParameter(f"expected {n} comma-separated {name}s, got {len(vals)}")
        return vals
    return parse


if __name__ == "__main__":  # pragma: no cover
    main()
