"""``geckoopt correct``: the measurement correction of Section 4.1 for whole recordings."""
from __future__ import annotations

import json

import click


@click.command("correct")
@click.argument("recordings", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output HDF5 file (one group per recording).")
@click.option("--solver", type=click.Choice(["gn", "socp", "ipopt", "sqpmethod", "fatrop"]), default=None,
              help="gn = Levenberg-Marquardt of the lsq form [default for lsq]; socp = sequential conic "
                   "programming of the paper form, exact [default for paper]; ipopt, sqpmethod (either "
                   "form), fatrop (lsq).")
@click.option("--form", type=click.Choice(["lsq", "paper"]), default="lsq", show_default=True,
              help="Objective: squared norms (lsq) or the paper's norms of equation (14).")
@click.option("--weights", default="1,1,1", show_default=True,
              help="w_x,w_alpha,w_eps of equation (14): per px (per cm for cm data), per deg, per deg.")
@click.option("--mode", type=click.Choice(["batch", "sequence"]), default="batch", show_default=True,
              help="batch: frames side by side; sequence: in order, warm-started from the previous frame.")
@click.option("--workers", type=int, default=2, show_default=True, help="Threads.")
@click.option("--chunk", "chunk_size", type=int, default=4096, show_default=True,
              help="Frames per chunk (written as they finish; a restarted run skips finished chunks).")
@click.option("--robot", default="vS11", show_default=True, type=click.Choice(["vS11", "v40"]))
@click.option("--unit", default="px", show_default=True, type=click.Choice(["px", "cm"]),
              help="Length unit of the recordings' positions.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as a JSON object.")
def cli(recordings, output, solver, form, weights, mode, workers, chunk_size, robot, unit, as_json):
    """Correct every frame of RECORDINGS (a geckoopt recording HDF5) to the nearest model pose.

    Frames whose data cannot fix the pose are flagged, never guessed.
    """
    from tqdm import tqdm

    from ..correction import Corrector, Weights, correct_file
    from ..recording import read_recordings

    if chunk_size < 1:
        raise click.BadParameter("must be at least 1", param_hint="--chunk")
    try:
        w = Weights.parse(weights)
        corrector = Corrector(robot=robot, unit=unit, weights=w, form=form, solver=solver, workers=workers)
        total = sum(len(r) for r in read_recordings(recordings).values())
    except ValueError as e:
        raise click.ClickException(str(e)) from None
    with tqdm(total=total, unit="frame", disable=as_json, leave=False) as bar:
        try:
            summary = correct_file(recordings, output, corrector, chunk_size=chunk_size, mode=mode,
                                   progress=bar.update)
        except ValueError as e:
            raise click.ClickException(str(e)) from None
    if as_json:
        click.echo(json.dumps({k: summary[k] for k in ("frames", "corrected", "flagged", "frames_per_s")}))
    else:
        share = summary["flagged"] / summary["frames"] if summary["frames"] else 0.0
        click.echo(f"{summary['frames']} frames in {summary['recordings']} recordings: "
                   f"{summary['corrected']} corrected, {summary['flagged']} flagged ({100 * share:.2f}%), "
                   f"{summary['frames_per_s']:.0f} frames/s ({corrector.solver}, {corrector.form}) -> {output}")
