"""``geckoopt gaitlaw``: motion per cycle from recordings, and gait-law fits of eq. (45)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import click

from . import float_list


@click.group("gaitlaw")
def cli():
    """Gait laws from data: extract the motion per cycle, fit eq. (45), evaluate it."""


def _load(paths, correct: bool):
    """name -> Recording from lab logs (.csv/.txt) and recording files (.h5)."""
    from ..logs import parse_params, read_log
    from ..motion import corrected_recording
    from ..recording import read_recordings

    recs = {}
    for p in paths:
        p = Path(p)
        if p.suffix.lower() in (".h5", ".hdf5"):
            try:
                got = read_recordings(p)
            except (OSError, ValueError) as e:
                raise click.ClickException(str(e)) from None
            for name, rec in got.items():
                key = p.stem if len(got) == 1 else name
                recs[key if key not in recs else f"{p.stem}/{name}"] = rec
            continue
        try:
            rec = read_log(p)
        except (OSError, ValueError) as e:
            raise click.ClickException(str(e)) from None
        name = p.stem if p.stem not in recs and not p.stem.endswith("-record") else f"{p.parent.name}/{p.stem}"
        recs[name] = rec
    for name, rec in recs.items():
        if not (math.isfinite(rec.q1) and math.isfinite(rec.q2)):
            qq = parse_params(rec.source or name)  # e.g. a recording file of a log
            if math.isfinite(qq["q1"]):
                rec.q1, rec.q2 = qq["q1"], qq["q2"]
    if correct:
        out = {}
        for name, rec in recs.items():
            out[name], counts = corrected_recording(rec)
            if counts["frames_not_corrected"]:
                click.echo(f"{name}: {counts['frames_not_corrected']} of {counts['frames']} frames not corrected "
                           f"(NaN)", err=True)
        recs = out
    return recs


@cli.command("extract")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", default="cycles.h5", show_default=True, type=click.Path(dir_okay=False),
              help="Per-gait table: HDF5, or JSON records if the name ends in .json.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON records (one per gait) instead of the table.")
@click.option("--cm-per-px", type=float, default=None,
              help="Camera scale for logs in px (default: the recording's, 0.112 cm/px).")
@click.option("--keep-first", is_flag=True, help="Keep the first cycle (Section 5.2 drops it).")
@click.option("--correct", is_flag=True, help="Correct every frame first (Section 4.1).")
@click.option("--min-cycles", type=int, default=1, show_default=True,
              help="Fail when a recording gives fewer usable cycles.")
def extract_cmd(inputs, output, as_json, cm_per_px, keep_first, correct, min_cycles):
    """Δε (deg), Δx forward, Δy left (cm) per cycle of each LOG_OR_REC, with spread and count."""
    from ..h5io import atomic_write_text
    from ..motion import extract, motions_to_records, write_motions

    recs = _load(inputs, correct)
    try:
        motions = extract(recs, cm_per_px=cm_per_px, drop_first=not keep_first, min_cycles=min_cycles)
    except ValueError as e:
        raise click.ClickException(str(e)) from None
    attrs = dict(correct=bool(correct), drop_first=not keep_first,
                 cm_per_px=float("nan") if cm_per_px is None else cm_per_px)
    records = motions_to_records(motions)
    if Path(output).suffix.lower() == ".json":
        atomic_write_text(output, json.dumps(records, indent=1))
    else:
        write_motions(output, motions, attrs)
    if as_json:
        click.echo(json.dumps(records, indent=1))
        return
    click.echo(f"{'gait':<28} {'q1':>5} {'q2':>5} {'Δε/deg':>8} {'±':>5} {'Δx/cm':>7} {'±':>5} "
               f"{'Δy/cm':>7} {'±':>5} {'cycles':>6} {'dropped':>7}")
    for g in motions:
        dropped = g.drops.get("cycles_unmeasured", 0)
        click.echo(f"{g.name[-28:]:<28} {g.q1:5g} {g.q2:5g} {g.deps_deg:8.2f} {g.deps_deg_std:5.2f} "
                   f"{g.dx_cm:7.2f} {g.dx_cm_std:5.2f} {g.dy_cm:7.2f} {g.dy_cm_std:5.2f} {g.n_cycles:6d} {dropped:7d}")
    click.echo(f"wrote {output} ({len(motions)} gaits)")


def _read_table(path):
    from ..motion import GaitMotion, read_motions

    p = Path(path)
    if p.suffix.lower() == ".json":
        try:
            recs = json.loads(p.read_text())
            return [GaitMotion(name=r.get("name", ""), source=r.get("source", ""), drops=r.get("drops", {}),
                               **{k: (float("nan") if r.get(k) is None else r[k]) for k in
                                  ("q1", "q2", "c1", "deps_deg", "dx_cm", "dy_cm", "deps_deg_std", "dx_cm_std",
                                   "dy_cm_std", "n_cycles", "deps_lstsq_deg")}) for r in recs]
        except (ValueError, KeyError, TypeError) as e:
            raise click.ClickException(f"{p}: not a gait table from 'gaitlaw extract --json' ({e})") from None
    try:
        return read_motions(p)
    except (OSError, ValueError) as e:
        raise click.ClickException(str(e)) from None


@cli.command("fit")
@click.argument("table", type=click.Path(exists=True, dir_okay=False))
@click.option("--order", type=int, default=2, show_default=True, help="Total degree of eq. (45).")
@click.option("--symmetric", is_flag=True, help="Mirror symmetry: Δε, Δy odd in q2, Δx even.")
@click.option("--constraint", "constraints", multiple=True,
              help="OUTPUT:KIND[:VAR], e.g. dx:nonneg, dx:increasing:q1, deps:opposite_sign:q2 (cvxpy+OSQP).")
@click.option("--weighted", is_flag=True, help="Weight each gait by 1/(std²/n) of its cycles.")
@click.option("-o", "--output", default="law.h5", show_default=True, type=click.Path(dir_okay=False),
              help="The fitted law: HDF5, or JSON if the name ends in .json.")
@click.option("--json", "as_json", is_flag=True, help="Print the fitted law as JSON instead of the table.")
def fit_cmd(table, order, symmetric, constraints, weighted, output, as_json):
    """Fit the gait law of eq. (45) to a per-gait TABLE (from 'gaitlaw extract')."""
    from ..gaitlaw import GaitLawModel, weights_from_spread
    from ..motion import fit_data
    from ..solvers import SolveError

    motions = _read_table(table)
    try:
        X, y, s, n = fit_data(motions)
        w = weights_from_spread(s, n) if weighted else None
        model = GaitLawModel(order=order, symmetric=symmetric, constraints=list(constraints)).fit(X, y, w)
    except (ValueError, SolveError) as e:
        raise click.ClickException(str(e)) from None
    model.save(output)
    if as_json:
        click.echo(json.dumps(model.to_dict(), indent=1))
        return
    click.echo(f"order {order}{' symmetric' if symmetric else ''} fit to {len(X)} gaits; "
               f"rms residual Δε {model.residual_rms_[0]:.2f} deg, Δx {model.residual_rms_[1]:.2f} cm, "
               f"Δy {model.residual_rms_[2]:.2f} cm")
    click.echo(f"{'i':>2} {'j':>2} {'a_ij Δε':>13} {'a_ij Δx':>13} {'a_ij Δy':>13}   (term q1^i q2^j, q1 in deg)")
    for row in model.coefficient_table():
        click.echo(f"{row['i']:2d} {row['j']:2d} {row['deps']:13.6g} {row['dx']:13.6g} {row['dy']:13.6g}")
    click.echo(f"wrote {output}")


@cli.command("eval")
@click.argument("law", type=click.Path(exists=True, dir_okay=False))
@click.option("--q1", callback=float_list(None, "step length"), required=True, help="Step length(s) in deg, e.g. 80 or 60,80.")
@click.option("--q2", callback=float_list(None, "steering"), required=True, help="Steering value(s), e.g. 0.3 or -0.5,0,0.5.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON records.")
def eval_cmd(law, q1, q2, as_json):
    """Motion per cycle predicted by a fitted gait LAW at (q1, q2)."""
    import numpy as np

    from ..gaitlaw import GaitLawModel

    try:
        model = GaitLawModel.load(law)
    except (OSError, ValueError) as e:
        raise click.ClickException(str(e)) from None
    X = np.array([[a, b] for a in q1 for b in q2], dtype=float)
    P = model.predict(X)
    if as_json:
        click.echo(json.dumps([dict(q1=float(a), q2=float(b), deps_deg=float(p[0]), dx_cm=float(p[1]),
                                    dy_cm=float(p[2])) for (a, b), p in zip(X, P)], indent=1))
        return
    click.echo(f"{'q1/deg':>7} {'q2':>6} {'Δε/deg':>9} {'Δx/cm':>8} {'Δy/cm':>8}")
    for (a, b), p in zip(X, P):
        click.echo(f"{a:7g} {b:6g} {p[0]:9.3f} {p[1]:8.3f} {p[2]:8.3f}")
