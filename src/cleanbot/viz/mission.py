"""Pictures of a whole mission: the map with rooms and the driven path, the coverage
heat-map (when each cell was first cleaned), and an animation of the run."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cleanbot.viz.figure import new_figure, save_figure

__all__ = ["save_mission_pictures", "save_cleaning_picture", "map_image", "save_animation"]


def map_image(grid, scale: int = 3) -> np.ndarray:
    """An RGB picture of an occupancy grid (row 0 at the top, as images go)."""
    img = np.full(grid.data.shape + (3,), 205, np.uint8)
    img[grid.free_mask()] = 255
    img[grid.occupied_mask()] = 30
    img = img[::-1]
    return np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)


def save_animation(out: str | os.PathLike, grid, path: np.ndarray, frames, *, scale: int = 3,
                   max_frames: int = 150, frame_ms: int = 80) -> Path | None:
    """An animated GIF of the driven path growing over the map (Pillow; written atomically).

    ``frames`` holds ``(time, n)`` pairs: at that time the robot had driven ``path[:n]``."""
    from PIL import Image, ImageDraw

    from cleanbot.core.atomic import atomic_open

    if grid is None or len(path) < 2 or not frames:
        return None
    # one palette for every frame: the map's three shades, the trail, the robot, the text
    palette = [255, 255, 255, 205, 205, 205, 30, 30, 30, 231, 111, 81, 31, 119, 180, 0, 0, 0]
    rgb = map_image(grid, scale)
    idx = np.zeros(rgb.shape[:2], np.uint8)
    idx[rgb[..., 0] == 205] = 1
    idx[rgb[..., 0] == 30] = 2
    trail = Image.fromarray(idx, mode="P")
    trail.putpalette(palette + [0] * (768 - len(palette)))
    step = max(1, len(frames) // max_frames)
    chosen = list(frames[::step]) + [frames[-1]]
    mx, my = grid.world_to_map(path[:, 0], path[:, 1])
    px = np.asarray(mx) * scale
    py = (grid.height - np.asarray(my)) * scale
    images = []
    draw = ImageDraw.Draw(trail)
    done = 1
    for t, n in chosen:
        n = max(2, min(int(n), len(path)))
        if n > done:
            pts = list(zip(px[done - 1 : n].tolist(), py[done - 1 : n].tolist(), strict=True))
            if len(pts) >= 2:
                draw.line(pts, fill=3, width=max(1, scale - 1))
            done = n
        frame = trail.copy()
        fd = ImageDraw.Draw(frame)
        r = 2 * scale
        fd.ellipse([px[n - 1] - r, py[n - 1] - r, px[n - 1] + r, py[n - 1] + r], fill=4)
        fd.text((4, 4), f"t = {t / 60.0:5.1f} min", fill=5)
        images.append(frame)
    out = Path(out)
    with atomic_open(out, "wb") as fh:
        images[0].save(fh, format="GIF", save_all=True, append_images=images[1:],
                       duration=frame_ms, loop=0, optimize=False)
    return out


def save_mission_pictures(out_dir: str | os.PathLike, grid, room_map, tracker,
                          path: np.ndarray, frames) -> list[Path]:
    """Write ``map.png`` (rooms and the driven path), ``coverage.png`` (heat-map) and
    ``run.gif`` (animation) into ``out_dir``; returns what was written."""
    from cleanbot.viz.navigation import draw_grid

    out_dir = Path(out_dir)
    written: list[Path] = []
    if grid is None:
        return written
    fig = new_figure()
    ax = fig.add_subplot(1, 1, 1)
    if room_map is not None:
        from cleanbot.viz.rooms import draw_rooms

        draw_rooms(ax, room_map, grid)
    else:
        draw_grid(ax, grid)
    if len(path) > 1:
        ax.plot(path[:, 0], path[:, 1], "-", color="#e76f51", lw=0.8, label="driven")
        ax.plot(*path[0], "o", color="#264653", ms=6, label="start / dock")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title("map, rooms and the driven path")
    written.append(save_figure(fig, out_dir / "map.png"))
    if tracker is not None:
        fig = new_figure()
        ax = fig.add_subplot(1, 1, 1)
        draw_grid(ax, grid)
        t = np.where(tracker.cleaned, tracker.first_time, np.nan) / 60.0
        x0, x1, y0, y1 = grid.extent()
        im = ax.imshow(np.ma.masked_invalid(t), origin="lower", extent=(x0, x1, y0, y1),
                       cmap="viridis", alpha=0.85, interpolation="nearest", zorder=2)
        fig.colorbar(im, ax=ax, label="first cleaned [min]", shrink=0.8)
        ax.set_title(f"coverage: {int(tracker.cleaned.sum())} cells cleaned")
        written.append(save_figure(fig, out_dir / "coverage.png"))
    gif = save_animation(out_dir / "run.gif", grid, np.asarray(path), frames)
    if gif is not None:
        written.append(gif)
    return written


def save_cleaning_picture(out: str | os.PathLike, grid, tracker, path: np.ndarray, masks: dict,
                          names, *, title: str = "") -> Path:
    """The map with the rooms asked for outlined, what was cleaned and the driven path."""
    from skimage import measure

    from cleanbot.viz.navigation import draw_grid

    fig = new_figure()
    ax = fig.add_subplot(1, 1, 1)
    draw_grid(ax, grid)
    x0, x1, y0, y1 = grid.extent()
    cleaned = np.where(tracker.cleaned, 1.0, np.nan)
    ax.imshow(np.ma.masked_invalid(cleaned), origin="lower", extent=(x0, x1, y0, y1),
              cmap="summer", alpha=0.55, vmin=0, vmax=1, interpolation="nearest", zorder=2)
    res = grid.resolution
    for n in names:
        for c in measure.find_contours(masks[n].astype(float), 0.5):
            ax.plot(x0 + (c[:, 1] + 0.5) * res, y0 + (c[:, 0] + 0.5) * res, "-",
                    color="#264653", lw=1.2, zorder=3)
        r, cc = np.nonzero(masks[n])
        ax.text(x0 + (cc.mean() + 0.5) * res, y0 + (r.mean() + 0.5) * res, n, ha="center",
                fontsize=9, weight="bold", zorder=5)
    if len(path) > 1:
        ax.plot(path[:, 0], path[:, 1], "-", color="#e76f51", lw=0.7, zorder=4)
    ax.set_title(title)
    return save_figure(fig, out)
