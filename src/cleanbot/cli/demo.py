"""``cleanbot demo`` (the whole autonomous mission) and ``cleanbot resume DIR``."""

from __future__ import annotations

import json
from pathlib import Path

import typer

__all__ = ["register"]


def _progress_display():
    """A rich status line fed by the executive's progress callback."""
    from rich.console import Console

    console = Console(stderr=True)
    status = console.status("starting")

    def on_progress(step, state, info):
        text = f"[bold]{state}[/bold] ({step})"
        if "area_m2" in info:
            text += f": {info['area_m2']:.1f} m² mapped, {info['sim_time'] / 60:.1f} sim min"
        if "room" in info:
            text += f": room {info['room']}"
        status.update(text)

    return status, on_progress


def _finish(ex) -> None:
    rep = ex.report()
    typer.echo(json.dumps({k: rep[k] for k in (
        "status", "explored_fraction", "coverage", "collisions", "falls", "distance_m",
        "sim_time_s", "wall_time_s", "compile_s")}))
    typer.echo(f"wrote {ex.out}/: map.yaml, rooms.yaml, report.json, map.png, coverage.png, "
               f"run.gif, bag/")


def register(app: typer.Typer) -> None:
    @app.command()
    def demo(
        world: str = typer.Option("home", help="World to run the mission in (name or file)."),
        out: Path = typer.Option(Path("cleanbot-demo"), "--out", "-o", help="Output folder."),
        seed: int = typer.Option(0, help="Seed of the simulator and the algorithms."),
        quick: bool = typer.Option(
            False, help="Clean only the first two rooms (for CI); exploration stays whole."
        ),
        room: list[str] = typer.Option([], "--room", help="Rooms to clean (default: all)."),
        order: str = typer.Option("shortest", help="Room order: shortest or given."),
        bag: bool = typer.Option(True, help="Record a rosbag2 (MCAP) of the run."),
    ) -> None:
        """Explore, map, find the rooms, clean them and come back — the whole mission."""
        from cleanbot.core.warmup import background_warmup
        from cleanbot.mission.executive import MissionExecutive, MissionParams

        params = MissionParams(world=world, seed=seed, rooms=tuple(room), order=order,
                               max_rooms=2 if quick else None, record_bag=bag)
        status, on_progress = _progress_display()
        ex = MissionExecutive(out, params, on_progress=on_progress)
        with status, background_warmup():
            ex.run()
        _finish(ex)

    @app.command()
    def resume(
        out: Path = typer.Argument(..., help="Folder of an interrupted mission."),
    ) -> None:
        """Continue an interrupted mission without re-cleaning what was done."""
        from cleanbot.core.warmup import background_warmup
        from cleanbot.mission.executive import MissionExecutive

        status, on_progress = _progress_display()
        ex = MissionExecutive.resume(out, on_progress=on_progress)
        with status, background_warmup():
            ex.run()
        _finish(ex)
