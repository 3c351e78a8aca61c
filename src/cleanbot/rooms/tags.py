"""Named rooms, spots, no-go zones and virtual walls of a map, stored as ``rooms.yaml``.

A :class:`RoomMap` is a label image in the map's geometry (which cell belongs to which
room) plus names: rooms (name, label, outline polygon), the doorways between them, named
spots ("dock", "sofa"), no-go polygons and virtual walls (two-point lines, as Valetudo has
them). It is stored as two files side by side, both written atomically:

``rooms.yaml``::

    schema: 1
    map: map.yaml                 # the occupancy map it belongs to (relative path)
    labels: rooms_labels.png      # 16-bit PNG, map image pixel frame (row 0 = top), 0 = none
    resolution: 0.05
    origin: [x, y, yaw]
    rooms:
      - {name: kitchen, label: 2, polygon: [[x, y], ...]}
    doorways:
      - {rooms: [kitchen, lounge], p0: [x, y], p1: [x, y], width: 0.9}
    spots:
      - {name: dock, x: 1.0, y: 1.6}
    no_go:
      - {name: rug, polygon: [[x, y], [x, y], [x, y]]}
    virtual_walls:
      - {name: stairs, points: [[x, y], [x, y]]}

Every edit (rename, merge, split, spots, zones) returns a new :class:`RoomMap`; names are
unique and an unknown name raises :class:`UnknownRoom`, whose message lists the known ones.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cleanbot.core.errors import ConfigError, MapError
from cleanbot.core.geometry import Pose2D
from cleanbot.maps.grid import OccupancyGrid

__all__ = [
    "SCHEMA",
    "UnknownRoom",
    "RoomTag",
    "DoorwayTag",
    "Spot",
    "NoGoZone",
    "VirtualWall",
    "RoomMap",
    "load_room_map",
    "name_from_world",
    "encode_label_image",
]

SCHEMA = 1
Point = tuple[float, float]


class UnknownRoom(ConfigError):
    """A room, spot or zone name that the room map does not have."""


def _check_name(name: Any, what: str) -> str:
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"{what} must be a non-empty name, got {name!r}")
    if name != name.strip():
        raise ConfigError(f"{what} must not start or end with blanks, got {name!r}")
    return name


def _point(p: Any, what: str) -> Point:
    if isinstance(p, str | bytes) or not isinstance(p, Sequence | np.ndarray) or len(p) != 2:
        raise ConfigError(f"{what} must be a point [x, y], got {p!r}")
    out = []
    for v in p:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise ConfigError(f"{what} must be a point of two numbers, got {p!r}")
        if not math.isfinite(float(v)):
            raise ConfigError(f"{what} must be finite, got {p!r}")
        out.append(float(v))
    return out[0], out[1]


def _points(pts: Any, what: str, n_min: int, n_max: int | None = None) -> tuple[Point, ...]:
    if isinstance(pts, str | bytes) or not isinstance(pts, Sequence | np.ndarray):
        raise ConfigError(f"{what} must be a list of points [[x, y], ...], got {pts!r}")
    out = tuple(_point(p, f"{what}[{i}]") for i, p in enumerate(pts))
    if len(out) >= 2 and n_min >= 3 and out[0] == out[-1]:
        out = out[:-1]
    if len(out) < n_min or (n_max is not None and len(out) > n_max):
        want = f"{n_min}" if n_max == n_min else f"at least {n_min}"
        raise ConfigError(f"{what} needs {want} points, got {len(out)}")
    return out


@dataclass(frozen=True, kw_only=True)
class RoomTag:
    """A named room: its label in the label image and its outline (world frame)."""

    name: str
    label: int
    polygon: tuple[Point, ...] = ()

    def __post_init__(self) -> None:
        _check_name(self.name, "room name")
        if isinstance(self.label, bool) or not isinstance(self.label, int | np.integer):
            raise ConfigError(f"room {self.name!r}: label must be an integer, got {self.label!r}")
        if not 1 <= int(self.label) <= 65535:
            raise ConfigError(f"room {self.name!r}: label must lie in 1..65535, got {self.label}")
        object.__setattr__(self, "label", int(self.label))
        if self.polygon:
            object.__setattr__(
                self, "polygon", _points(self.polygon, f"room {self.name!r} polygon", 3)
            )


@dataclass(frozen=True, kw_only=True)
class DoorwayTag:
    """A doorway between two rooms (by label): its door line and width."""

    rooms: tuple[int, int]
    p0: Point
    p1: Point
    width: float

    @property
    def center(self) -> Point:
        return (self.p0[0] + self.p1[0]) / 2, (self.p0[1] + self.p1[1]) / 2


@dataclass(frozen=True, kw_only=True)
class Spot:
    """A named place, e.g. ``dock`` or ``sofa``."""

    name: str
    x: float
    y: float

    def __post_init__(self) -> None:
        _check_name(self.name, "spot name")
        x, y = _point((self.x, self.y), f"spot {self.name!r}")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)


@dataclass(frozen=True, kw_only=True)
class NoGoZone:
    """A polygon the robot must never enter (three or more points)."""

    polygon: tuple[Point, ...]
    name: str = ""

    def __post_init__(self) -> None:
        import shapely

        pts = _points(self.polygon, f"no-go zone {self.name!r}".replace(" ''", ""), 3)
        geom = shapely.Polygon(pts)
        if not geom.is_valid or geom.area <= 0:
            raise ConfigError(f"no-go zone {self.name!r} is not a simple polygon with an area")
        object.__setattr__(self, "polygon", pts)


@dataclass(frozen=True, kw_only=True)
class VirtualWall:
    """A line the robot must never cross (two points)."""

    points: tuple[Point, Point]
    name: str = ""

    def __post_init__(self) -> None:
        pts = _points(self.points, f"virtual wall {self.name!r}".replace(" ''", ""), 2, 2)
        if pts[0] == pts[1]:
            raise ConfigError(f"virtual wall {self.name!r} has zero length")
        object.__setattr__(self, "points", pts)


def _grid_like(labels: np.ndarray, resolution: float, origin: Pose2D) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((1, 1), np.int8), resolution, origin)


@dataclass(frozen=True, kw_only=True, eq=False)
class RoomMap:
    """Rooms, doorways, spots, no-go zones and virtual walls of one map.

    Attributes
    ----------
    labels : ndarray of int32
        ``[row, col]`` in the map's geometry (row 0 at the origin); 0 = no room.
    resolution : float
    origin : Pose2D
    rooms : tuple of RoomTag
    doorways : tuple of DoorwayTag
    spots : tuple of Spot
    no_go : tuple of NoGoZone
    virtual_walls : tuple of VirtualWall
    map_file : str
        The occupancy map this belongs to (as written in ``rooms.yaml``), may be empty.
    """

    labels: np.ndarray
    resolution: float
    origin: Pose2D = Pose2D()
    rooms: tuple[RoomTag, ...] = ()
    doorways: tuple[DoorwayTag, ...] = ()
    spots: tuple[Spot, ...] = ()
    no_go: tuple[NoGoZone, ...] = ()
    virtual_walls: tuple[VirtualWall, ...] = ()
    map_file: str = ""
    _grid: OccupancyGrid = field(init=False, repr=False)

    def __post_init__(self) -> None:
        labels = np.asarray(self.labels)
        if labels.ndim != 2 or labels.size == 0:
            raise MapError(f"room label image must be a non-empty 2-D array, got {labels.shape}")
        if not np.issubdtype(labels.dtype, np.integer):
            raise MapError(f"room label image must hold integers, got {labels.dtype}")
        if labels.min() < 0 or labels.max() > 65535:
            raise MapError("room labels must lie in 0..65535")
        object.__setattr__(self, "labels", labels.astype(np.int32, copy=False))
        object.__setattr__(self, "rooms", tuple(self.rooms))
        object.__setattr__(self, "doorways", tuple(self.doorways))
        object.__setattr__(self, "spots", tuple(self.spots))
        object.__setattr__(self, "no_go", tuple(self.no_go))
        object.__setattr__(self, "virtual_walls", tuple(self.virtual_walls))
        object.__setattr__(self, "_grid", _grid_like(labels, self.resolution, self.origin))
        for what, items in (("room", self.rooms), ("spot", self.spots)):
            seen: set[str] = set()
            for it in items:
                if it.name in seen:
                    raise ConfigError(f"two {what}s are called {it.name!r}")
                seen.add(it.name)
        seen_labels: set[int] = set()
        for r in self.rooms:
            if r.label in seen_labels:
                raise ConfigError(f"two rooms have label {r.label}")
            seen_labels.add(r.label)
        for d in self.doorways:
            for lab in d.rooms:
                if lab not in seen_labels:
                    raise ConfigError(f"a doorway refers to label {lab}, which is no room")

    # --- construction ---------------------------------------------------------------
    @classmethod
    def from_segmentation(
        cls, seg, *, names: Sequence[str] | None = None, map_file: str = ""
    ) -> RoomMap:
        """Rooms of a :class:`~cleanbot.rooms.segmentation.RoomSegmentation`, named
        ``room_1``, ``room_2``, ... (or ``names``, one per room in label order)."""
        if names is not None and len(names) != len(seg.rooms):
            raise ConfigError(f"{len(names)} names given for {len(seg.rooms)} rooms")
        rooms = tuple(
            RoomTag(
                name=names[i] if names is not None else f"room_{r.label}",
                label=r.label,
                polygon=r.polygon,
            )
            for i, r in enumerate(seg.rooms)
        )
        doorways = tuple(
            DoorwayTag(rooms=d.rooms, p0=d.p0, p1=d.p1, width=d.width) for d in seg.doorways
        )
        return cls(
            labels=seg.labels,
            resolution=seg.resolution,
            origin=seg.origin,
            rooms=rooms,
            doorways=doorways,
            map_file=map_file,
        )

    # --- queries ---------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rooms)

    def _unknown(self, kind: str, name: str, known: Iterable[str]) -> UnknownRoom:
        known = ", ".join(known) or "none"
        return UnknownRoom(f"no {kind} called {name!r} (known {kind}s: {known})")

    def room(self, name: str) -> RoomTag:
        """The room called ``name``; :class:`UnknownRoom` lists the known names."""
        for r in self.rooms:
            if r.name == name:
                return r
        raise self._unknown("room", name, self.names)

    def room_by_label(self, label: int) -> RoomTag | None:
        for r in self.rooms:
            if r.label == label:
                return r
        return None

    def spot(self, name: str) -> Spot:
        for s in self.spots:
            if s.name == name:
                return s
        raise self._unknown("spot", name, (s.name for s in self.spots))

    def room_mask(self, name: str) -> np.ndarray:
        """Boolean mask (map geometry) of the cells of room ``name``."""
        return self.labels == self.room(name).label

    def room_of(self, x: float, y: float) -> str | None:
        """Name of the room containing the world point, or ``None``."""
        r, c = self._grid.world_to_cell(x, y)
        h, w = self.labels.shape
        if not (0 <= r < h and 0 <= c < w):
            return None
        tag = self.room_by_label(int(self.labels[r, c]))
        return tag.name if tag is not None else None

    def room_area_m2(self, name: str) -> float:
        return float(self.room_mask(name).sum()) * self.resolution**2

    def room_center(self, name: str) -> Point:
        """A point well inside room ``name``: its cell farthest from the room's border."""
        from scipy import ndimage

        mask = self.room_mask(name)
        if not mask.any():
            raise ConfigError(f"room {name!r} has no cells")
        d = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
        r, c = np.unravel_index(int(np.argmax(d)), d.shape)
        return self._grid.cell_to_world(int(r), int(c))

    def doorways_of(self, name: str) -> tuple[DoorwayTag, ...]:
        lab = self.room(name).label
        return tuple(d for d in self.doorways if lab in d.rooms)

    def neighbours(self, name: str) -> tuple[str, ...]:
        """Names of the rooms sharing a doorway with room ``name``."""
        lab = self.room(name).label
        out = set()
        for d in self.doorways:
            if lab in d.rooms:
                other = d.rooms[1] if d.rooms[0] == lab else d.rooms[0]
                tag = self.room_by_label(other)
                if tag is not None:
                    out.add(tag.name)
        return tuple(sorted(out))

    def keepout_zones(self):
        """The no-go zones and virtual walls as
        :class:`~cleanbot.maps.layers.keepout.KeepoutZone` for the costmap's keepout layer."""
        from cleanbot.maps.layers.keepout import KeepoutZone

        zones = [KeepoutZone(np.asarray(z.polygon, float), z.name) for z in self.no_go]
        zones += [KeepoutZone(np.asarray(w.points, float), w.name) for w in self.virtual_walls]
        return zones

    # --- edits -------------------------------------------------------------------------
    def _fresh_name(self, base: str) -> str:
        names = set(self.names)
        if base not in names:
            return base
        i = 2
        while f"{base}_{i}" in names:
            i += 1
        return f"{base}_{i}"

    def rename(self, old: str, new: str) -> RoomMap:
        """Rename room ``old`` to ``new`` (which must not be taken)."""
        tag = self.room(old)
        _check_name(new, "new room name")
        if new != old and new in self.names:
            raise ConfigError(f"there is already a room called {new!r}")
        rooms = tuple(replace(r, name=new) if r is tag else r for r in self.rooms)
        return replace(self, rooms=rooms)

    def _outline(self, labels: np.ndarray, label: int) -> tuple[Point, ...]:
        from cleanbot.rooms.segmentation import _to_world, label_outline

        mask = labels == label
        if not mask.any():
            return ()
        rc = label_outline(mask)
        world = _to_world(self._grid, rc[:, 0], rc[:, 1])
        return tuple((round(float(x), 6), round(float(y), 6)) for x, y in world)

    def merge(self, a: str, b: str, name: str | None = None) -> RoomMap:
        """Merge rooms ``a`` and ``b`` into one room (called ``name``, default ``a``).

        The doorways between them disappear; ``b``'s other doorways now lead to the merged
        room. The merged room keeps ``a``'s label."""
        ta, tb = self.room(a), self.room(b)
        if ta is tb:
            raise ConfigError(f"cannot merge room {a!r} with itself")
        new_name = a if name is None else _check_name(name, "merged room name")
        if new_name not in (a, b) and new_name in self.names:
            raise ConfigError(f"there is already a room called {new_name!r}")
        labels = np.where(self.labels == tb.label, ta.label, self.labels).astype(np.int32)
        merged = RoomTag(name=new_name, label=ta.label, polygon=self._outline(labels, ta.label))
        rooms = tuple(merged if r is ta else r for r in self.rooms if r is not tb)
        doorways = []
        for d in self.doorways:
            pair = tuple(ta.label if x == tb.label else x for x in d.rooms)
            if pair[0] == pair[1]:
                continue
            doorways.append(replace(d, rooms=(min(pair), max(pair))))
        return replace(self, labels=labels, rooms=rooms, doorways=tuple(doorways))

    def split(self, name: str, p0: Point, p1: Point, new_name: str | None = None) -> RoomMap:
        """Split room ``name`` along the straight line through ``p0`` and ``p1``.

        The part on the left of ``p0 → p1`` keeps the name and label; the part on the right
        becomes a new room (``new_name``, default ``<name>_2``) with a new label, and the
        doorway between them is their new shared border."""
        from cleanbot.rooms.segmentation import doorways_from_labels

        tag = self.room(name)
        p0, p1 = _point(p0, "split line start"), _point(p1, "split line end")
        if p0 == p1:
            raise ConfigError("the split line needs two different points")
        part_name = self._fresh_name(f"{name}_2") if new_name is None else new_name
        _check_name(part_name, "new room name")
        if part_name in self.names:
            raise ConfigError(f"there is already a room called {part_name!r}")
        mask = self.labels == tag.label
        rows, cols = np.nonzero(mask)
        xs, ys = self._grid.cell_to_world(rows, cols)
        xs, ys = np.atleast_1d(xs), np.atleast_1d(ys)
        cross = (p1[0] - p0[0]) * (ys - p0[1]) - (p1[1] - p0[1]) * (xs - p0[0])
        right = cross < 0
        min_cells = 1
        if right.sum() < min_cells or (~right).sum() < min_cells:
            raise ConfigError(f"the line {p0} - {p1} does not cross room {name!r}")
        new_label = int(max((r.label for r in self.rooms), default=0)) + 1
        if new_label > 65535:
            raise ConfigError("too many rooms (labels are 16-bit)")
        labels = self.labels.copy()
        labels[rows[right], cols[right]] = new_label
        pair_only = np.where(np.isin(labels, (tag.label, new_label)), labels, 0)
        inner = doorways_from_labels(pair_only, self._grid)
        kept = RoomTag(name=name, label=tag.label, polygon=self._outline(labels, tag.label))
        part = RoomTag(name=part_name, label=new_label, polygon=self._outline(labels, new_label))
        rooms = tuple(kept if r is tag else r for r in self.rooms) + (part,)
        # doorways of the old room now belong to whichever part touches them
        doorways = []
        for d in self.doorways:
            if tag.label in d.rooms:
                other = d.rooms[1] if d.rooms[0] == tag.label else d.rooms[0]
                own = self._side_label(labels, d, tag.label, new_label)
                d = replace(d, rooms=(min(own, other), max(own, other)))
            doorways.append(d)
        doorways += [DoorwayTag(rooms=x.rooms, p0=x.p0, p1=x.p1, width=x.width) for x in inner]
        return replace(self, labels=labels, rooms=rooms, doorways=tuple(doorways))

    def _side_label(self, labels: np.ndarray, d: DoorwayTag, a: int, b: int) -> int:
        """Which of labels ``a``/``b`` lies nearer the doorway's centre."""
        cells = np.argwhere(np.isin(labels, (a, b)))
        xs, ys = self._grid.cell_to_world(cells[:, 0], cells[:, 1])
        cx, cy = d.center
        i = int(np.argmin((np.atleast_1d(xs) - cx) ** 2 + (np.atleast_1d(ys) - cy) ** 2))
        return int(labels[cells[i, 0], cells[i, 1]])

    def add_spot(self, name: str, x: float, y: float) -> RoomMap:
        """Add (or move) the named spot."""
        spot = Spot(name=name, x=x, y=y)
        spots = tuple(s for s in self.spots if s.name != name) + (spot,)
        return replace(self, spots=spots)

    def remove_spot(self, name: str) -> RoomMap:
        self.spot(name)
        return replace(self, spots=tuple(s for s in self.spots if s.name != name))

    def add_no_go(self, polygon: Sequence[Point], name: str = "") -> RoomMap:
        return replace(self, no_go=self.no_go + (NoGoZone(polygon=tuple(polygon), name=name),))

    def add_virtual_wall(self, p0: Point, p1: Point, name: str = "") -> RoomMap:
        wall = VirtualWall(points=(tuple(p0), tuple(p1)), name=name)
        return replace(self, virtual_walls=self.virtual_walls + (wall,))

    def remove_no_go(self, which: int | str) -> RoomMap:
        """Remove a no-go zone by index (0-based) or name."""
        i = self._zone_index(self.no_go, which, "no-go zone")
        return replace(self, no_go=self.no_go[:i] + self.no_go[i + 1 :])

    def remove_virtual_wall(self, which: int | str) -> RoomMap:
        """Remove a virtual wall by index (0-based) or name."""
        i = self._zone_index(self.virtual_walls, which, "virtual wall")
        return replace(self, virtual_walls=self.virtual_walls[:i] + self.virtual_walls[i + 1 :])

    def _zone_index(self, items, which, kind: str) -> int:
        if isinstance(which, int | np.integer) and not isinstance(which, bool):
            if not 0 <= which < len(items):
                raise ConfigError(f"there is no {kind} {which} (there are {len(items)})")
            return int(which)
        for i, z in enumerate(items):
            if z.name == which:
                return i
        raise self._unknown(kind, str(which), (z.name for z in items if z.name))

    # --- files -----------------------------------------------------------------------
    def to_dict(self, labels_file: str) -> dict:
        """The ``rooms.yaml`` document (``labels_file`` as given)."""
        by_label = {r.label: r.name for r in self.rooms}
        o = self.origin
        return {
            "schema": SCHEMA,
            "map": self.map_file,
            "labels": labels_file,
            "resolution": self.resolution,
            "origin": [o.x, o.y, o.theta],
            "rooms": [
                {"name": r.name, "label": r.label, "polygon": [list(p) for p in r.polygon]}
                for r in self.rooms
            ],
            "doorways": [
                {
                    "rooms": [by_label[d.rooms[0]], by_label[d.rooms[1]]],
                    "p0": list(d.p0),
                    "p1": list(d.p1),
                    "width": round(float(d.width), 6),
                }
                for d in self.doorways
            ],
            "spots": [{"name": s.name, "x": s.x, "y": s.y} for s in self.spots],
            "no_go": [
                {"name": z.name, "polygon": [list(p) for p in z.polygon]} for z in self.no_go
            ],
            "virtual_walls": [
                {"name": w.name, "points": [list(p) for p in w.points]}
                for w in self.virtual_walls
            ],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``path`` (``rooms.yaml``) and its label image ``<stem>_labels.png`` beside
        it, both atomically (label image first)."""
        import yaml

        from cleanbot.core.atomic import atomic_write_bytes, atomic_write_text

        p = Path(path)
        if p.suffix.lower() not in (".yaml", ".yml"):
            raise MapError(f"{p}: a room map file name must end in .yaml or .yml")
        if not p.parent.is_dir():
            raise MapError(f"{p}: directory {p.parent} does not exist")
        labels_name = f"{p.stem}_labels.png"
        doc = self.to_dict(labels_name)
        text = (
            "# cleanbot rooms: names, doorways, spots, no-go zones and virtual walls\n"
            + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
        )
        try:
            atomic_write_bytes(p.parent / labels_name, encode_label_image(self.labels))
            atomic_write_text(p, text)
        except OSError as exc:
            raise MapError(f"{p}: cannot write room map ({' '.join(str(exc).split())})") from None
        return p


def encode_label_image(labels: np.ndarray) -> bytes:
    """A label image (map geometry, row 0 at the origin) as a 16-bit grey PNG in picture
    order (row 0 = top), the frame of the map's own image."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(labels[::-1].astype(np.uint16))).save(buf, format="PNG")
    return buf.getvalue()


def _read_labels(path: Path, where: str) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise MapError(f"{where}: label image {path} does not exist")
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode not in ("I;16", "I;16B", "I;16L", "I", "L"):
                raise MapError(f"{where}: label image {path} must be 8- or 16-bit grey")
            a = np.asarray(im).astype(np.int64)
    except UnidentifiedImageError:
        raise MapError(f"{where}: label image {path} is not a readable image") from None
    except OSError as exc:
        raise MapError(f"{where}: cannot read label image {path} ({exc})") from None
    return np.ascontiguousarray(a[::-1]).astype(np.int32)


def load_room_map(path: str | os.PathLike[str]) -> RoomMap:
    """Read and validate a ``rooms.yaml`` file and its label image.

    Raises
    ------
    MapError
        One line naming the file and what is wrong with it.
    """
    import yaml

    p = Path(path).expanduser()
    if not p.is_file():
        raise MapError(f"{p}: room map file does not exist")
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{p}: cannot read room map ({' '.join(str(exc).split())})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise MapError(f"{p}: malformed YAML{at}") from None
    if not isinstance(doc, dict):
        raise MapError(f"{p}: a room map must be a mapping of keys")
    where = str(p)
    if doc.get("schema") != SCHEMA:
        raise MapError(f"{where}: unsupported schema {doc.get('schema')!r} (expected {SCHEMA})")
    for key in ("labels", "resolution", "origin", "rooms"):
        if key not in doc or doc[key] is None:
            raise MapError(f"{where}: missing key {key!r}")
    try:
        res = doc["resolution"]
        if isinstance(res, bool) or not isinstance(res, int | float) or not res > 0:
            raise ConfigError(f"resolution must be a positive number, got {res!r}")
        origin = doc["origin"]
        if not isinstance(origin, list) or len(origin) != 3:
            raise ConfigError(f"origin must be [x, y, yaw], got {origin!r}")
        ox, oy = _point(origin[:2], "origin")
        yaw = _point([origin[2], 0.0], "origin yaw")[0]
        if not isinstance(doc["labels"], str) or not doc["labels"].strip():
            raise ConfigError(f"labels must be a file name, got {doc['labels']!r}")
        labels_path = Path(doc["labels"])
        if not labels_path.is_absolute():
            labels_path = p.parent / labels_path
        labels = _read_labels(labels_path, where)
        rooms = []
        for i, r in enumerate(_seq(doc, "rooms")):
            if not isinstance(r, dict):
                raise ConfigError(f"rooms[{i}] must be a mapping")
            rooms.append(
                RoomTag(name=r.get("name"), label=r.get("label"), polygon=r.get("polygon") or ())
            )
        label_of: dict[str, int] = {}
        for r in rooms:
            if r.name in label_of:
                raise ConfigError(f"two rooms are called {r.name!r}")
            label_of[r.name] = r.label
        doorways = []
        for i, d in enumerate(_seq(doc, "doorways")):
            if not isinstance(d, dict):
                raise ConfigError(f"doorways[{i}] must be a mapping")
            pair = d.get("rooms")
            if not isinstance(pair, list) or len(pair) != 2:
                raise ConfigError(f"doorways[{i}].rooms must be two room names, got {pair!r}")
            for nm in pair:
                if nm not in label_of:
                    known = ", ".join(label_of) or "none"
                    raise ConfigError(f"doorways[{i}] names room {nm!r} (known rooms: {known})")
            la, lb = sorted((label_of[pair[0]], label_of[pair[1]]))
            width = d.get("width")
            if isinstance(width, bool) or not isinstance(width, int | float) or width <= 0:
                raise ConfigError(f"doorways[{i}].width must be a positive number")
            doorways.append(
                DoorwayTag(
                    rooms=(la, lb),
                    p0=_point(d.get("p0"), f"doorways[{i}].p0"),
                    p1=_point(d.get("p1"), f"doorways[{i}].p1"),
                    width=float(width),
                )
            )
        spots = []
        for i, s in enumerate(_seq(doc, "spots")):
            if not isinstance(s, dict):
                raise ConfigError(f"spots[{i}] must be a mapping")
            spots.append(Spot(name=s.get("name"), x=s.get("x"), y=s.get("y")))
        no_go = []
        for i, z in enumerate(_seq(doc, "no_go")):
            if not isinstance(z, dict):
                raise ConfigError(f"no_go[{i}] must be a mapping")
            no_go.append(NoGoZone(polygon=z.get("polygon"), name=z.get("name") or ""))
        walls = []
        for i, w in enumerate(_seq(doc, "virtual_walls")):
            if not isinstance(w, dict):
                raise ConfigError(f"virtual_walls[{i}] must be a mapping")
            walls.append(VirtualWall(points=w.get("points"), name=w.get("name") or ""))
        map_file = doc.get("map") or ""
        if not isinstance(map_file, str):
            raise ConfigError(f"map must be a file name, got {map_file!r}")
        present = set(np.unique(labels).tolist()) - {0}
        missing = present - {r.label for r in rooms}
        if missing:
            raise ConfigError(
                f"label image holds labels {sorted(missing)[:5]} that no room lists"
            )
        return RoomMap(
            labels=labels,
            resolution=float(res),
            origin=Pose2D(ox, oy, yaw),
            rooms=tuple(rooms),
            doorways=tuple(doorways),
            spots=tuple(spots),
            no_go=tuple(no_go),
            virtual_walls=tuple(walls),
            map_file=map_file,
        )
    except ConfigError as exc:
        raise MapError(f"{where}: {exc}") from None


def _seq(doc: dict, key: str) -> list:
    v = doc.get(key)
    if v is None:
        return []
    if not isinstance(v, list):
        raise ConfigError(f"{key} must be a list, got {type(v).__name__}")
    return v


def name_from_world(room_map: RoomMap, world, *, min_overlap: float = 0.3) -> RoomMap:
    """Name each room after the world room its cells overlap most (the simulator stands in
    for the user naming rooms).

    A world room's name goes to the segment with the largest overlap; other segments that
    overlap it most get ``<name>_2``, ``<name>_3``, ... Segments of which less than
    ``min_overlap`` lies in any world room keep their names.
    """
    import shapely

    labels = room_map.labels
    rows, cols = np.nonzero(labels)
    if rows.size == 0 or not world.rooms:
        return room_map
    xs, ys = room_map._grid.cell_to_world(rows, cols)
    lab = labels[rows, cols]
    n = int(labels.max()) + 1
    counts = np.bincount(lab, minlength=n).astype(float)
    overlap = np.zeros((len(world.rooms), n))
    for i, room in enumerate(world.rooms):
        inside = shapely.contains_xy(shapely.Polygon(room.polygon), xs, ys)
        overlap[i] = np.bincount(lab[inside], minlength=n)
    best = np.argmax(overlap, axis=0)
    frac = overlap[best, np.arange(n)] / np.maximum(counts, 1)
    # assign names: strongest overlaps first
    order = sorted(
        (r for r in room_map.rooms if frac[r.label] >= min_overlap),
        key=lambda r: -overlap[best[r.label], r.label],
    )
    new_names: dict[int, str] = {}
    used: dict[str, int] = {}
    for r in order:
        base = world.rooms[int(best[r.label])].name
        k = used.get(base, 0) + 1
        used[base] = k
        new_names[r.label] = base if k == 1 else f"{base}_{k}"
    taken = set(new_names.values())
    rooms = []
    for r in room_map.rooms:
        name = new_names.get(r.label)
        if name is None:
            name = r.name
            i = 2
            while name in taken:
                name = f"{r.name}_{i}"
                i += 1
        taken.add(name)
        rooms.append(replace(r, name=name))
    return replace(room_map, rooms=tuple(rooms))
