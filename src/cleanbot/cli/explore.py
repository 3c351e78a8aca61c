"""``cleanbot explore``: map an unknown world on the robot's own, by frontier exploration.

Writes ``DIR/map.pgm`` + ``DIR/map.yaml`` (map_server format), ``DIR/exploration.png``
(the map with the driven path) and ``DIR/summary.json``; a progress bar shows the
explored area while the simulator runs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

__all__ = ["register", "run_exploration"]


def run_exploration(world, *, seed: int = 0, selector: str = "ours", time_limit: float = 1200.0,
                    wall_time_limit: float | None = None, robot=None, on_progress=None,
                    actors: bool = True):
    """Explore ``world`` in the simulator; returns ``(result, figures)`` where ``figures``
    compare the map with the world's ground truth (explored fraction, agreement)."""
    from cleanbot.core.errors import ConfigError
    from cleanbot.exploration import ExploreLiteSelector, PathCostSelector
    from cleanbot.exploration.evaluation import explored_fraction, map_agreement, reachable_free
    from cleanbot.mission.explorer import Explorer, ExplorerParams
    from cleanbot.sim.simulator import Simulator

    if robot is None:
        from cleanbot.robot.description import load_robot_model

        robot = load_robot_model()
    choices = {"ours": PathCostSelector, "explore_lite": ExploreLiteSelector}
    if selector not in choices:
        raise ConfigError(f"selector must be one of {', '.join(choices)}, got {selector!r}")
    sim = Simulator(world, robot, seed=seed, actors=actors)
    start = sim.pose
    params = ExplorerParams(time_limit=time_limit, wall_time_limit=wall_time_limit)
    explorer = Explorer(sim, robot, selector=choices[selector](), params=params,
                        initial=start, on_progress=on_progress)
    result = explorer.run()
    res = result.map.resolution
    truth = world.ground_truth_map(res)
    with_drops = world.ground_truth_map(res, drop_as_occupied=True)
    drop = (with_drops.data >= 65) & (truth.data < 65)
    reach = reachable_free(with_drops, (start.x, start.y))
    figures = {
        "explored_fraction": round(explored_fraction(result.map, truth, reach), 4),
        "map_agreement": round(map_agreement(result.map, truth, drop), 4),
        "reachable_free_m2": round(float(reach.sum()) * res * res, 3),
        "true_collisions": int(sim.collisions),
        "fell": bool(sim.done),
    }
    return result, figures


def _explore(w, seed: int, selector: str, time_limit: float, progress: bool):
    """Run the exploration, with a progress bar of the mapped area when ``progress``."""
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        total = max(w.free_area_m2(0.05), 1.0)
        with Progress(TextColumn("exploring"), BarColumn(),
                      TextColumn("{task.fields[area]:.1f} m² mapped, {task.fields[t]:.0f} s"),
                      TimeElapsedColumn(), transient=True) as bar:
            task = bar.add_task("explore", total=total, area=0.0, t=0.0)

            def show(_explorer, now, area):
                bar.update(task, completed=min(area, total), area=area, t=now)

            result, figures = run_exploration(w, seed=seed, selector=selector,
                                              time_limit=time_limit, on_progress=show)
    else:
        result, figures = run_exploration(w, seed=seed, selector=selector,
                                          time_limit=time_limit)
    return result, figures


def register(app: typer.Typer) -> None:
    """Add the ``explore`` command to ``app``."""

    @app.command()
    def explore(
        world: str = typer.Option("home", help="Built-in world name or a world/map/image file."),
        out: Path = typer.Option(Path("explore"), "--out", "-o",
                                 help="Directory for map.pgm/map.yaml, exploration.png, "
                                 "summary.json."),
        seed: int = typer.Option(0, help="Simulator seed (sensor noise, start pose)."),
        selector: str = typer.Option("ours", help="Frontier selector: ours or explore_lite."),
        time_limit: float = typer.Option(1200.0, help="Hard limit of simulated seconds."),
        progress: bool = typer.Option(True, help="Show a progress bar."),
    ) -> None:
        """Explore a world in the simulator until no reachable frontier is left."""
        from cleanbot.core.atomic import atomic_write_text
        from cleanbot.core.errors import ConfigError
        from cleanbot.core.warmup import background_warmup
        from cleanbot.io.ros_map import save_map
        from cleanbot.sim.world import load_world
        from cleanbot.viz.exploration import save_exploration_picture

        if not (time_limit > 0 and math.isfinite(time_limit)):
            raise ConfigError(f"--time-limit must be a positive number, got {time_limit}")
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {out}: exists and is not a directory")
        w = load_world(world, seed=seed)
        out.mkdir(parents=True, exist_ok=True)
        with background_warmup():
            result, figures = _explore(w, seed, selector, time_limit, progress)
        save_map(result.map, out / "map.yaml")
        save_exploration_picture(result, out / "exploration.png",
                                 title=f"{w.name}: {result.reason}, {result.distance:.1f} m "
                                 f"in {result.sim_time / 60:.1f} min")
        summary = {"world": w.name, "seed": seed, "selector": selector,
                   **result.summary(), **figures}
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        typer.echo(
            f"{result.reason}: {figures['explored_fraction']:.1%} of the reachable floor mapped "
            f"({result.explored_area:.1f} m²), {result.distance:.1f} m in "
            f"{result.sim_time / 60:.1f} simulated min, {result.collisions} collisions, "
            f"{result.cliff_events} cliff stops; wrote {out}/map.yaml, exploration.png, "
            "summary.json"
        )
        if result.fell or not result.complete:
            raise typer.Exit(1)
