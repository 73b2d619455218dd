"""``geckoopt draw``: plot poses to a PNG."""
from __future__ import annotations

import click

from . import float_list


@click.command("draw")
@click.option("--alpha", callback=float_list(5, "angle"), help="Bending angles α0..α4 in deg, e.g. 0,90,90,0,90.")
@click.option("--gait", "gait", callback=float_list(2, "number"),
              help="q1,q2: draw the gait law's two extreme poses A and B instead.")
@click.option("--c1", type=float, default=1.0, show_default=True, help="Additional bending of the gait law.")
@click.option("--eps", type=float, default=90.0, show_default=True, help="Heading ε in deg.")
@click.option("--p1", callback=float_list(2, "coordinate"), default="0,0", show_default=True,
              help="Position of OM (torso front), in the robot's length unit.")
@click.option("--fix", callback=float_list(4, "flag"), default=None,
              help="Fixation of feet FL,FR,RL,RR (1 = fixed); default from the gait law, else none.")
@click.option("--ell", callback=float_list(5, "length"), default=None, help="Limb lengths ℓ0..ℓ4 (default: nominal).")
@click.option("--robot", default="vS11", show_default=True, type=click.Choice(["vS11", "v40"]))
@click.option("-o", "--output", default="pose.png", show_default=True, type=click.Path(dir_okay=False))
def cli(alpha, gait, c1, eps, p1, fix, ell, robot, output):
    """Plot a pose (arcs, feet; fixed feet filled) to a PNG."""
    from ..draw import draw_poses
    from ..gait import extreme_poses
    from ..pose import Pose
    from ..robot import get_robot

    if (alpha is None) == (gait is None):
        raise click.UsageError("give exactly one of --alpha or --gait")
    r = get_robot(robot)
    lengths = ell if ell is not None else r.lengths
    if gait is not None:
        q1, q2 = gait
        (aA, fA), (aB, fB) = extreme_poses(q1, q2, c1)
        poses = [Pose(aA, lengths, eps, p1, fix or fA), Pose(aB, lengths, eps, p1, fix or fB)]
        titles = [f"pose A: q1={q1:g}°, q2={q2:g}", f"pose B: q1={q1:g}°, q2={q2:g}"]
    else:
        poses = [Pose(alpha, lengths, eps, p1, fix or (0, 0, 0, 0))]
        titles = ["α = [" + ", ".join(f"{a:g}" for a in alpha) + "]°"]
    draw_poses(poses, output, titles=titles, unit="cm")
    click.echo(f"wrote {output}")
