"""``geckoopt import``: lab logs (DATA.md) into one HDF5 file, one recording group per log."""
from __future__ import annotations

import os
from pathlib import Path

import click


def _group_names(paths: list[Path]) -> list[str]:
    """Group name of each log: its path relative to the logs' common folder, without suffix
    (e.g. 'c110_redo/q1_50q2_-01'); just the stem for a single log."""
    res = [p.resolve() for p in paths]
    if len(res) == 1:
        return [res[0].stem]
    common = Path(os.path.commonpath([str(p.parent) for p in res]))
    return [p.relative_to(common).with_suffix("").as_posix() for p in res]


@click.command("import")
@click.argument("logs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="HDF5 file to write (atomically; nothing is written if any log is bad).")
@click.option("--robot", default="vS11", show_default=True, help="Robot version of the logs.")
def cli(logs, output, robot):
    """Read lab logs LOG.csv... (folders: every *.csv below) into one HDF5 file.

    One group per log, named after its path; q1, q2, c1 parsed from the path
    (q1_<Q1>q2_<Q2>, -05 = -0.5; series folder c110 -> c1 = 1.0).
    """
    from ..logs import LogFormatError, read_log
    from ..recording import write_recordings

    files: list[Path] = []
    for p in logs:
        if p.is_dir():
            found = sorted(p.rglob("*.csv"))
            if not found:
                raise click.ClickException(f"{p}: no *.csv logs in this folder")
            files.extend(found)
        else:
            files.append(p)
    recs = {}
    try:
        for name, f in zip(_group_names(files), files):
            recs[name] = read_log(f, robot=robot)
    except LogFormatError as e:
        raise click.ClickException(str(e)) from None
    write_recordings(output, recs, attrs=dict(created_by="geckoopt import", n_logs=len(recs)))
    rows = sum(len(r) for r in recs.values())
    click.echo(f"wrote {output}: {len(recs)} logs, {rows} rows")
