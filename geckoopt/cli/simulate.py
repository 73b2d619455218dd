"""``geckoopt simulate``: stress-minimising pose simulation of gaits (MODEL.md §3-4)."""
from __future__ import annotations

import json

import click


def _weights(value):
    from ..robot import get_weights
    try:
        return get_weights(value)
    except ValueError as e:
        raise click.BadParameter(str(e)) from None


@click.group("simulate")
def cli():
    """Simulate gaits with the pose simulation (angles deg, lengths cm)."""


@cli.command("gait")
@click.option("--q1", type=float, required=True, help="Step length q1 (deg).")
@click.option("--q2", type=float, required=True, help="Steering q2 (−0.5..0.5; < 0 turns counter-clockwise).")
@click.option("--c1", type=float, default=1.0, show_default=True, help="Additional bending.")
@click.option("--c1-fixed-only", is_flag=True, help="Apply c1 only to the legs of fixed feet.")
@click.option("--weights", default="schiller2020", show_default=True,
              help="f_l,f_o,f_a or a name (schiller2020, modified, paper).")
@click.option("--robot", default="vS11", show_default=True, type=click.Choice(["vS11", "v40"]))
@click.option("--cycles", type=int, default=1, show_default=True)
@click.option("--start", type=click.Choice(["A", "B"]), default=None, help="First pose (default: A for q2 ≥ 0, B else).")
@click.option("--solver", default=None, help="socp (default), ipopt, sqpmethod or fatrop.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON (keys deps_deg, dx_cm, dy_cm, stress, status).")
@click.option("--png", type=click.Path(dir_okay=False), default=None, help="Write a strip of the poses.")
def gait(q1, q2, c1, c1_fixed_only, weights, robot, cycles, start, solver, as_json, png):
    """Per-cycle motion (Δε, Δx forward, Δy left) and stress of one gait."""
    from ..simulation import PoseSimulator, simulate_gait
    w = _weights(weights)
    sim = PoseSimulator(robot, w, solver=solver, strict=False)
    g = simulate_gait(q1, q2, c1, cycles=cycles, weights=w, start=start, c1_fixed_only=c1_fixed_only,
                      simulator=sim)
    if png:
        from ..draw import draw_poses
        titles = [f"{n}: J={j:.1f}" + ("" if s.ok else " FAILED") for n, j, s in zip(g.names, g.stress, g.statuses)]
        draw_poses(g.poses, png, titles=titles, unit="cm")
    out = {"deps_deg": g.deps_deg.tolist(), "dx_cm": g.dx_cm.tolist(), "dy_cm": g.dy_cm.tolist(),
           "stress": g.stress.tolist(), "status": [s.status for s in g.statuses],
           "displacement_cm": g.displacement_cm.tolist()}
    if as_json:
        click.echo(json.dumps(out))
    else:
        click.echo(f"gait q1={q1:g} q2={q2:g} c1={c1:g} weights={w} robot={robot}")
        for k in range(len(g.deps_deg)):
            click.echo(f"cycle {k + 1}: Δε = {g.deps_deg[k]:8.3f} deg  Δx = {g.dx_cm[k]:7.3f} cm  Δy = {g.dy_cm[k]:7.3f} cm")
        for n, j, s in zip(g.names, g.stress, g.statuses):
            click.echo(f"pose {n}: J = {j:10.4f}  {s.status} ({s.solver_status})")
        if png:
            click.echo(f"wrote {png}")
    if not g.ok:
        raise SystemExit(2)


@cli.command("sweep")
@click.option("--q1", "q1", default="30:90:10", show_default=True, help="q1 values: start:stop:step or a,b,c (deg).")
@click.option("--q2", "q2", default="-0.5:0.5:0.1", show_default=True, help="q2 values: start:stop:step or a,b,c.")
@click.option("--c1", "c1", default="1", show_default=True, help="c1 values: start:stop:step or a,b,c.")
@click.option("--c1-fixed-only", is_flag=True)
@click.option("--weights", multiple=True, default=("schiller2020",), show_default=True,
              help="f_l,f_o,f_a or a name; repeat for several sets.")
@click.option("--robot", default="vS11", show_default=True, type=click.Choice(["vS11", "v40"]))
@click.option("--cycles", type=int, default=1, show_default=True)
@click.option("--solver", default=None)
@click.option("--workers", type=int, default=1, show_default=True, help="Worker processes.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="HDF5 file.")
@click.option("--png", type=click.Path(dir_okay=False), default=None, help="Heatmaps of Δε and mean stress.")
def sweep_cmd(q1, q2, c1, c1_fixed_only, weights, robot, cycles, solver, workers, output, png):
    """Simulate a grid of gaits; write the per-cycle motion and stress to HDF5."""
    from ..sweep import parse_range, sweep
    try:
        q1v, q2v, c1v = parse_range(q1), parse_range(q2), parse_range(c1)
    except ValueError as e:
        raise click.BadParameter(str(e)) from None
    ws = [_weights(w) for w in weights]
    r = sweep(q1v, q2v, c1v, ws, robot=robot, solver=solver, cycles=cycles, c1_fixed_only=c1_fixed_only,
              workers=workers)
    r.write_h5(output)
    n_bad = int((~r.converged).sum())
    click.echo(f"wrote {output}: {r.converged.size} poses, {n_bad} failed solves")
    if png:
        _heatmaps(r, png)
        click.echo(f"wrote {png}")
    if n_bad:
        raise SystemExit(2)


def _heatmaps(r, path):
    import matplotlib.pyplot as plt
    nw = len(r.weights)
    fig, axes = plt.subplots(nw, 2, figsize=(9, 3.4 * nw), squeeze=False)
    for i in range(nw):
        for ax, data, lab in ((axes[i, 0], r.deps_deg[i, 0, :, :, 0], "Δε per cycle (deg)"),
                              (axes[i, 1], r.mean_stress[i, 0], "mean stress J")):
            im = ax.imshow(data, origin="lower", aspect="auto",
                           extent=[r.q2[0], r.q2[-1], r.q1[0], r.q1[-1]], cmap="viridis")
            fig.colorbar(im, ax=ax, label=lab)
            ax.set_xlabel("q2")
            ax.set_ylabel("q1 (deg)")
            ax.set_title(f"weights {tuple(float(v) for v in r.weights[i])}, c1={r.c1[0]:g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
