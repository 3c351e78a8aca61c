"""Session-wide test settings."""

from __future__ import annotations

import os
import shutil
import tempfile

_saved: dict[str, str | None] = {}


def pytest_configure(config):
    """Robot models read by the tests (and by the commands they start) are cached in a
    directory of the session, not in the user's ``~/.cache`` (set before collection:
    test modules read the model when they are imported)."""
    _saved["before"] = os.environ.get("CLEANBOT_CACHE_DIR")
    _saved["dir"] = tempfile.mkdtemp(prefix="cleanbot-cache-")
    os.environ["CLEANBOT_CACHE_DIR"] = _saved["dir"]


def pytest_unconfigure(config):
    if "dir" not in _saved:
        return
    shutil.rmtree(_saved.pop("dir"), ignore_errors=True)
    before = _saved.pop("before")
    if before is None:
        os.environ.pop("CLEANBOT_CACHE_DIR", None)
    else:
        os.environ["CLEANBOT_CACHE_DIR"] = before
