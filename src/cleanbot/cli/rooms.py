"""``cleanbot rooms``: segment a map into rooms, name them, and edit spots and no-go zones.

::

    cleanbot rooms segment --map map.yaml [--world home] [--out rooms.yaml] [--picture rooms.png]
    cleanbot rooms segment --image plan.png --resolution 0.05 --labels labels.png
    cleanbot rooms list [--rooms rooms.yaml]
    cleanbot rooms rename OLD NEW
    cleanbot rooms merge A B [--name NAME]
    cleanbot rooms split NAME --line "x1,y1 x2,y2" [--name NEW]
    cleanbot rooms spot NAME X,Y
    cleanbot rooms nogo add "x1,y1 x2,y2 x3,y3" [--name NAME]  /  nogo remove NAME|INDEX
    cleanbot rooms wall add "x1,y1 x2,y2" [--name NAME]        /  wall remove NAME|INDEX

Every editing command reads ``--rooms`` (default ``rooms.yaml``), applies the edit and
writes the file back atomically (with a fresh picture when ``--picture`` is given).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import typer

from cleanbot.core.errors import ConfigError

__all__ = ["register", "parse_points"]

_ROOMS = typer.Option(Path("rooms.yaml"), "--rooms", "-r", help="The rooms.yaml file to edit.")
_PICTURE = typer.Option(None, "--picture", help="Also draw the rooms to this picture.")


def parse_points(text: str, what: str, n_min: int, n_max: int | None = None):
    """``"x1,y1 x2,y2 ..."`` → list of (x, y); a clear error otherwise.

    >>> parse_points("0,0 1.5,2", "--line", 2, 2)
    [(0.0, 0.0), (1.5, 2.0)]
    """
    out = []
    for tok in text.replace(";", " ").split():
        parts = tok.split(",")
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(f"{what}: {tok!r} is not a point X,Y") from None
        if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{what}: {tok!r} is not a point X,Y")
        out.append((vals[0], vals[1]))
    if len(out) < n_min or (n_max is not None and len(out) > n_max):
        want = str(n_min) if n_max == n_min else f"at least {n_min}"
        raise ConfigError(f"{what} needs {want} points \"x,y x,y ...\", got {len(out)}")
    return out


def _grid_for(room_map, rooms_path: Path):
    """The occupancy map a room map refers to, if it can be read."""
    from cleanbot.io.ros_map import load_map

    if not room_map.map_file:
        return None
    p = Path(room_map.map_file)
    if not p.is_absolute():
        p = rooms_path.parent / p
    if p.suffix.lower() not in (".yaml", ".yml") or not p.is_file():
        return None
    return load_map(p)


def _write(room_map, rooms_path: Path, picture: Path | None) -> None:
    room_map.save(rooms_path)
    typer.echo(f"wrote {rooms_path}")
    if picture is not None:
        from cleanbot.viz.rooms import save_rooms_picture

        save_rooms_picture(room_map, picture, grid=_grid_for(room_map, rooms_path))
        typer.echo(f"wrote {picture}")


def _edit(rooms_path: Path, picture: Path | None, fn) -> None:
    from cleanbot.rooms.tags import load_room_map

    _write(fn(load_room_map(rooms_path)), rooms_path, picture)


def _index_or_name(text: str):
    return int(text) if text.strip().lstrip("-").isdigit() else text


def register(app: typer.Typer) -> None:
    """Add the ``rooms`` command group to ``app``."""
    rooms = typer.Typer(
        no_args_is_help=True,
        help="Rooms: segment a map, name rooms, spots, no-go zones and virtual walls.",
    )
    nogo = typer.Typer(no_args_is_help=True, help="No-go zones (polygons the robot never enters).")
    wall = typer.Typer(no_args_is_help=True, help="Virtual walls (lines the robot never crosses).")
    rooms.add_typer(nogo, name="nogo")
    rooms.add_typer(wall, name="wall")
    app.add_typer(rooms, name="rooms")

    @rooms.command()
    def segment(
        map_: Path | None = typer.Option(None, "--map", help="map_server YAML to segment."),
        image: Path | None = typer.Option(None, "--image", help="Floor-plan picture to segment."),
        resolution: float = typer.Option(0.05, help="Metres per pixel of --image."),
        world: str | None = typer.Option(
            None, help="Name rooms by overlap with this world's rooms (default map: its own)."
        ),
        out: Path = typer.Option(Path("rooms.yaml"), "--out", "-o", help="rooms.yaml to write."),
        picture: Path | None = _PICTURE,
        labels: Path | None = typer.Option(
            None, "--labels", help="Also write the label image (16-bit PNG, picture frame)."
        ),
    ) -> None:
        """Split a map into rooms; write rooms.yaml (+ label image) and optionally a picture."""
        from cleanbot.io.ros_map import load_floor_plan, load_map
        from cleanbot.rooms.segmentation import segment_rooms
        from cleanbot.rooms.tags import RoomMap, encode_label_image, name_from_world

        if map_ is not None and image is not None:
            raise ConfigError("give either --map or --image, not both")
        w = None
        if world is not None:
            from cleanbot.sim.world import load_world

            w = load_world(world)
        map_file = ""
        if map_ is not None:
            grid = load_map(map_)
            map_file = os.path.relpath(Path(map_).resolve(), Path(out).resolve().parent)
        elif image is not None:
            grid = load_floor_plan(image, resolution)
            map_file = os.path.relpath(Path(image).resolve(), Path(out).resolve().parent)
        elif w is not None:
            grid = w.ground_truth_map(0.05)
        else:
            raise ConfigError("give a map to segment: --map MAP.yaml, --image PLAN.png or --world")
        seg = segment_rooms(grid)
        room_map = RoomMap.from_segmentation(seg, map_file=map_file)
        if w is not None:
            room_map = name_from_world(room_map, w)
        if labels is not None:
            from cleanbot.core.atomic import atomic_write_bytes

            atomic_write_bytes(labels, encode_label_image(room_map.labels))
            typer.echo(f"wrote {labels}")
        typer.echo(f"{len(room_map.rooms)} rooms, {len(room_map.doorways)} doorways")
        room_map.save(out)
        typer.echo(f"wrote {out}")
        if picture is not None:
            from cleanbot.viz.rooms import save_rooms_picture

            save_rooms_picture(room_map, picture, grid=grid)
            typer.echo(f"wrote {picture}")

    @rooms.command("list")
    def list_(rooms_path: Path = _ROOMS) -> None:
        """List the rooms (area, neighbours), spots, no-go zones and virtual walls."""
        from cleanbot.rooms.tags import load_room_map

        rm = load_room_map(rooms_path)
        for r in rm.rooms:
            nb = ", ".join(rm.neighbours(r.name)) or "-"
            typer.echo(f"room {r.name}: {rm.room_area_m2(r.name):.1f} m2, doors to {nb}")
        for s in rm.spots:
            typer.echo(f"spot {s.name}: {s.x:.2f}, {s.y:.2f}")
        for i, z in enumerate(rm.no_go):
            typer.echo(f"no-go {i} {z.name or '-'}: {len(z.polygon)} points")
        for i, v in enumerate(rm.virtual_walls):
            (x0, y0), (x1, y1) = v.points
            typer.echo(f"wall {i} {v.name or '-'}: {x0:.2f},{y0:.2f} {x1:.2f},{y1:.2f}")

    @rooms.command()
    def rename(
        old: str = typer.Argument(..., help="Current room name."),
        new: str = typer.Argument(..., help="New room name."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Rename a room."""
        _edit(rooms_path, picture, lambda rm: rm.rename(old, new))

    @rooms.command()
    def merge(
        a: str = typer.Argument(..., help="First room (its name is kept by default)."),
        b: str = typer.Argument(..., help="Second room."),
        name: str | None = typer.Option(None, "--name", help="Name of the merged room."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Merge two rooms into one."""
        _edit(rooms_path, picture, lambda rm: rm.merge(a, b, name))

    @rooms.command()
    def split(
        name: str = typer.Argument(..., help="Room to split."),
        line: str = typer.Option(..., "--line", help='Split line "x1,y1 x2,y2" (metres).'),
        new_name: str | None = typer.Option(None, "--name", help="Name of the new part."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Split a room along the line through two points (the right-hand part is new)."""
        p0, p1 = parse_points(line, "--line", 2, 2)
        _edit(rooms_path, picture, lambda rm: rm.split(name, p0, p1, new_name))

    @rooms.command()
    def spot(
        name: str = typer.Argument(..., help="Spot name, e.g. dock or sofa."),
        at: str = typer.Argument(..., help="Position X,Y (metres)."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Add (or move) a named spot."""
        (x, y), = parse_points(at, "spot position", 1, 1)
        _edit(rooms_path, picture, lambda rm: rm.add_spot(name, x, y))

    @nogo.command("add")
    def nogo_add(
        points: str = typer.Argument(..., help='Polygon "x1,y1 x2,y2 x3,y3 ..." (metres).'),
        name: str = typer.Option("", "--name", help="Name of the zone."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Add a no-go zone."""
        pts = parse_points(points, "no-go zone", 3)
        _edit(rooms_path, picture, lambda rm: rm.add_no_go(pts, name))

    @nogo.command("remove")
    def nogo_remove(
        which: str = typer.Argument(..., help="Zone name or index (see `rooms list`)."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Remove a no-go zone."""
        _edit(rooms_path, picture, lambda rm: rm.remove_no_go(_index_or_name(which)))

    @wall.command("add")
    def wall_add(
        points: str = typer.Argument(..., help='Line "x1,y1 x2,y2" (metres).'),
        name: str = typer.Option("", "--name", help="Name of the wall."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Add a virtual wall."""
        p0, p1 = parse_points(points, "virtual wall", 2, 2)
        _edit(rooms_path, picture, lambda rm: rm.add_virtual_wall(p0, p1, name))

    @wall.command("remove")
    def wall_remove(
        which: str = typer.Argument(..., help="Wall name or index (see `rooms list`)."),
        rooms_path: Path = _ROOMS,
        picture: Path | None = _PICTURE,
    ) -> None:
        """Remove a virtual wall."""
        _edit(rooms_path, picture, lambda rm: rm.remove_virtual_wall(_index_or_name(which)))
