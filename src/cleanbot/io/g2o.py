"""Read and write 2-D pose graphs in the g2o text format.

Supported lines (whitespace separated; ``#`` starts a comment line; blank lines skipped)::

    VERTEX_SE2 id x y theta
    EDGE_SE2   i j dx dy dtheta I11 I12 I13 I22 I23 I33
    FIX        id [id ...]

``EDGE_SE2`` carries the pose of vertex ``j`` in vertex ``i``'s frame and the upper
triangle of its information matrix, row by row. Vertex ids may be any distinct
non-negative integers in any order: node ``k`` of the returned :class:`PoseGraph` is the
vertex with the ``k``-th smallest id, and edges may name vertices defined further down.

Errors are strict: a malformed line (wrong number of fields, a field that is not a
number, a non-finite value, a duplicate vertex, an edge or ``FIX`` naming an unknown
vertex, an information matrix that is not symmetric positive definite) raises
:class:`~cleanbot.core.errors.LogFormatError` whose message names the file and the line
number. Other element types (``VERTEX_XY``, ``EDGE_SE2_XY``, ``PARAMS_*`` …) raise too,
unless ``ignore_unknown=True``, in which case they are skipped and one
:class:`UserWarning` counts them. Files ending in ``.gz`` are read and written gzipped.
"""

from __future__ import annotations

import gzip
import math
import os
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

from cleanbot.core.errors import ConfigError, LogFormatError
from cleanbot.slam.pose_graph import PoseGraph

__all__ = ["read_g2o", "write_g2o"]

_EDGE_FIELDS = 11
_VERTEX_FIELDS = 4


def _open_text(path: Path, mode: str):
    if path.suffix == ".gz":
        return gzip.open(path, mode + "t", encoding="utf-8", newline="\n")
    return open(path, mode, encoding="utf-8", newline="\n")


def _int(token: str, what: str, where: str) -> int:
    try:
        value = int(token)
    except ValueError:
        raise LogFormatError(f"{where}: {what} {token!r} is not an integer") from None
    if value < 0:
        raise LogFormatError(f"{where}: {what} {value} is negative")
    return value


def _floats(tokens: list[str], where: str) -> list[float]:
    try:
        values = [float(t) for t in tokens]
    except ValueError as exc:
        raise LogFormatError(f"{where}: not a number ({exc})") from None
    if not all(math.isfinite(v) for v in values):
        raise LogFormatError(f"{where}: non-finite value")
    return values


def read_g2o(path: str | os.PathLike[str], *, ignore_unknown: bool = False) -> PoseGraph:
    """Read a g2o ``VERTEX_SE2`` / ``EDGE_SE2`` file into a :class:`PoseGraph`.

    Parameters
    ----------
    path : path-like
        The ``.g2o`` file (or ``.g2o.gz``).
    ignore_unknown : bool
        Skip element types other than ``VERTEX_SE2``, ``EDGE_SE2`` and ``FIX`` (with one
        warning) instead of raising.

    Returns
    -------
    PoseGraph
        Nodes in ascending vertex-id order; ``FIX`` vertices fixed.

    Raises
    ------
    LogFormatError
        On the first malformed line (the message gives ``path:line``), or when the file
        cannot be read.
    """
    path = Path(path)
    vertices: dict[int, tuple[int, list[float]]] = {}
    edges: list[tuple[int, int, int, list[float]]] = []
    fixes: list[tuple[int, int]] = []
    unknown: Counter[str] = Counter()
    try:
        with _open_text(path, "r") as fh:
            for lineno, line in enumerate(fh, start=1):
                tokens = line.split()
                if not tokens or tokens[0].startswith("#"):
                    continue
                tag, fields = tokens[0], tokens[1:]
                where = f"{path}:{lineno}"
                if tag == "VERTEX_SE2":
                    if len(fields) != _VERTEX_FIELDS:
                        raise LogFormatError(
                            f"{where}: VERTEX_SE2 expects {_VERTEX_FIELDS} values "
                            f"(id x y theta), got {len(fields)}"
                        )
                    vid = _int(fields[0], "vertex id", where)
                    if vid in vertices:
                        raise LogFormatError(
                            f"{where}: duplicate vertex id {vid} "
                            f"(first defined on line {vertices[vid][0]})"
                        )
                    vertices[vid] = (lineno, _floats(fields[1:], where))
                elif tag == "EDGE_SE2":
                    if len(fields) != _EDGE_FIELDS:
                        raise LogFormatError(
                            f"{where}: EDGE_SE2 expects {_EDGE_FIELDS} values "
                            f"(i j dx dy dtheta I11 I12 I13 I22 I23 I33), got {len(fields)}"
                        )
                    a = _int(fields[0], "vertex id", where)
                    b = _int(fields[1], "vertex id", where)
                    edges.append((lineno, a, b, _floats(fields[2:], where)))
                elif tag == "FIX":
                    if not fields:
                        raise LogFormatError(f"{where}: FIX expects at least one vertex id")
                    fixes.extend((lineno, _int(f, "vertex id", where)) for f in fields)
                elif ignore_unknown:
                    unknown[tag] += 1
                else:
                    raise LogFormatError(
                        f"{where}: unsupported element {tag!r} "
                        "(expected VERTEX_SE2, EDGE_SE2 or FIX)"
                    )
    except OSError as exc:
        raise LogFormatError(f"cannot read g2o file {path}: {exc}") from None
    except UnicodeDecodeError as exc:
        raise LogFormatError(f"{path}: not a text file ({exc.reason})") from None

    graph = PoseGraph()
    index: dict[int, int] = {}
    for vid in sorted(vertices):
        index[vid] = graph.add_node(vertices[vid][1])

    def node(vid: int, lineno: int) -> int:
        try:
            return index[vid]
        except KeyError:
            raise LogFormatError(f"{path}:{lineno}: unknown vertex id {vid}") from None

    for lineno, a, b, v in edges:
        i, j = node(a, lineno), node(b, lineno)
        info = np.array([[v[3], v[4], v[5]], [v[4], v[6], v[7]], [v[5], v[7], v[8]]], dtype=float)
        try:
            graph.add_edge(i, j, v[:3], info)
        except ConfigError as exc:
            raise LogFormatError(f"{path}:{lineno}: EDGE_SE2 {a} {b}: {exc}") from None
    for lineno, vid in fixes:
        graph.fix(node(vid, lineno))
    if unknown:
        listed = ", ".join(f"{tag} x{count}" for tag, count in sorted(unknown.items()))
        warnings.warn(f"{path}: skipped unsupported g2o elements: {listed}", stacklevel=2)
    return graph


def write_g2o(graph: PoseGraph, path: str | os.PathLike[str]) -> None:
    """Write ``graph`` as a g2o file, atomically (temp file + ``os.replace``).

    Vertices get ids ``0 … N−1`` (the node indices); explicitly fixed nodes are listed
    on one ``FIX`` line; edges follow in :attr:`PoseGraph.edges` order. Numbers are
    written with the shortest representation that reads back bit-exactly.

    Parameters
    ----------
    graph : PoseGraph
    path : path-like
        Destination; a ``.gz`` suffix writes a gzipped file.
    """
    path = Path(path)
    lines: list[str] = []
    for k, (x, y, th) in enumerate(graph.poses.tolist()):
        lines.append(f"VERTEX_SE2 {k} {x!r} {y!r} {th!r}\n")
    if graph.fixed:
        lines.append("FIX " + " ".join(str(k) for k in sorted(graph.fixed)) + "\n")
    for e in graph.edges:
        z = e.z.tolist()
        om = e.information
        upper = [om[0, 0], om[0, 1], om[0, 2], om[1, 1], om[1, 2], om[2, 2]]
        numbers = " ".join(repr(float(v)) for v in (*z, *upper))
        lines.append(f"EDGE_SE2 {e.i} {e.j} {numbers}\n")

    from cleanbot.core.atomic import atomic_open

    data = "".join(lines).encode("utf-8")
    with atomic_open(path, "wb") as raw:
        if path.suffix == ".gz":
            with gzip.GzipFile(fileobj=raw, mode="wb", filename="", mtime=0) as gz:
                gz.write(data)
        else:
            raw.write(data)
