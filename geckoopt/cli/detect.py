"""``geckoopt detect``: AprilTags in a video or a folder of images -> an HDF5 recording."""
from __future__ import annotations

from pathlib import Path

import click


@click.command("detect")
@click.argument("source", type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="HDF5 file to write (atomically; nothing is written on an unreadable frame).")
@click.option("--name", default=None, help="Recording group name (default: the source's stem).")
@click.option("--robot", default="vS11", show_default=True, help="Robot version in the recording.")
@click.option("--phi-b", "phi_b", type=float, default=None, help="Branch angle φ_B of eq. (6), deg (default 70).")
@click.option("--no-refine", is_flag=True, help="Skip the sub-pixel edge refinement.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
def cli(source, output, name, robot, phi_b, no_refine, progress):
    """Detect tags 0-6 (36h11) in SOURCE (a video, an image folder or an image).

    Writes one recording: positions (eq. 3), actuator angles (eq. 5-6), heading
    (eq. 7) and the target (tag 6), with the raw corners and centres (px; corner
    order p0 bottom-left, p1 bottom-right, p2 top-right, p3 top-left) as extras.
    """
    from ..recording import write_recordings
    from ..tags import PHI_B_DEG
    from ..vision import VisionError, detect_source, track_to_recording

    try:
        track = detect_source(source, refine=not no_refine, progress=progress)
    except VisionError as e:
        raise click.ClickException(str(e)) from None
    rec = track_to_recording(track, robot=robot, phi_b_deg=PHI_B_DEG if phi_b is None else phi_b)
    write_recordings(output, {name or Path(source).stem or "camera": rec},
                     attrs=dict(created_by="geckoopt detect", source=str(source)))
    n = len(rec)
    seen = (track.centres[:, :6, 0] == track.centres[:, :6, 0]).sum(axis=0)
    click.echo(f"wrote {output}: {n} frames; robot tags seen per id: " + ", ".join(map(str, seen.tolist())))
