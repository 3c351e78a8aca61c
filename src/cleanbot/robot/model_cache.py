"""The cache of robot models read from their descriptions.

A model read by :func:`cleanbot.robot.description.robot_model_from_xml` is pickled into a
cache file (in ``$CLEANBOT_CACHE_DIR``, else ``$XDG_CACHE_HOME/cleanbot`` or
``~/.cache/cleanbot``) named by a hash of the expanded XML, of the code that reads it and
of the parsers' versions; a later process that expands the same XML loads the model from
there instead of importing ``yourdfpy``. Only files owned by the user, in a directory no
one else can write to, are read; only the model's own classes are unpickled from them; a
file that does not load is ignored (and the XML read again).
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
from pathlib import Path
from typing import Any

from cleanbot.robot.model import RobotModel

__all__ = ["cache_dir", "cache_file", "load", "store"]


#: What a cache file may hold: the model's classes, nothing else.
_CACHED_CLASSES = frozenset(
    [("cleanbot.robot.model", name) for name in
     ("RobotModel", "LidarSpec", "ImuSpec", "EncoderSpec", "CliffSensorSpec", "BumperSpec")]
    + [("cleanbot.core.geometry", "Pose2D")]
)


def cache_dir() -> Path | None:
    """Where read models are kept (see the module notes); ``None`` when no absolute
    place is known (no home directory)."""
    root = os.environ.get("CLEANBOT_CACHE_DIR")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                 ".cache")
        root = os.path.join(base, "cleanbot")
    return Path(root) if os.path.isabs(root) else None


@functools.lru_cache(maxsize=1)
def _reader_digest() -> bytes:
    """Hash of what turns XML into a model: the code of the description reader, of the
    model and of its poses, and the versions of the packages that parse it."""
    from importlib import metadata

    from cleanbot.core import geometry
    from cleanbot.robot import description, model

    h = hashlib.sha256()
    for module in (description.__file__, model.__file__, geometry.__file__):
        h.update(Path(module).read_bytes())
    for dist in ("cleanbot", "yourdfpy", "lxml", "xacro"):
        try:
            h.update(f"{dist}={metadata.version(dist)};".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{dist}=?;".encode())
    return h.digest()


def cache_file(xml: str, source: str) -> Path | None:
    """The cache file of a description, or ``None`` (no cache)."""
    try:
        root = cache_dir()
        if root is None:
            return None
        h = hashlib.sha256(_reader_digest())
        h.update(source.encode("utf-8", "surrogateescape") + b"\0"
                 + xml.encode("utf-8", "surrogateescape"))
    except (OSError, UnicodeError):  # the code is not in plain files, say: no cache
        return None
    return root / f"robot-{h.hexdigest()[:40]}.pickle"


def _private(st: os.stat_result) -> bool:
    """Owned by this user and writable by no one else."""
    return st.st_uid == os.getuid() and not st.st_mode & 0o022


class _ModelUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in _CACHED_CLASSES:
            raise pickle.UnpicklingError(f"{module}.{name} is not part of a robot model")
        return super().find_class(module, name)


def load(path: Path | None) -> RobotModel | None:
    """The model kept in ``path``, or ``None`` (absent, not private, not a model)."""
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            if not (_private(os.fstat(f.fileno())) and _private(os.stat(path.parent))):
                return None  # someone else could have put it there
            model = _ModelUnpickler(f).load()
    except Exception:  # absent, unreadable, truncated, foreign: read the XML instead
        return None
    return model if isinstance(model, RobotModel) else None


def store(path: Path | None, model: RobotModel) -> None:
    """Keep ``model`` in ``path`` (nothing when there is no place for it)."""
    if path is None:
        return
    from cleanbot.core.atomic import atomic_write_bytes

    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        if _private(os.stat(path.parent)):
            atomic_write_bytes(path, pickle.dumps(model, protocol=pickle.HIGHEST_PROTOCOL))
            os.chmod(path, 0o600)
    except OSError:  # a read-only home: no cache, the next process reads the XML again
        pass
