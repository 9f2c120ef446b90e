"""Where the installed ROS packages are, for processes started without a sourced setup file.

ament_index (and the recorder's message definitions, ``<prefix>/share/<pkg>/msg/``) look only in
``AMENT_PREFIX_PATH``. A colcon install or a sourced ROS sets it; a virtual environment with the
ROS wheels from PyPI does not — activated the usual way (``source .venv/bin/activate``) or called
by its path, the commands would find no message definitions. The wheels install into
``sys.prefix`` (with ``share/ament_index`` there), so that prefix is the default.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def default_ament_prefix_path() -> str:
    """``AMENT_PREFIX_PATH``, set to ``sys.prefix`` first when it is unset or empty and that prefix
    holds an ament index (child processes inherit it); a path someone set is left alone."""
    if not os.environ.get("AMENT_PREFIX_PATH") and (Path(sys.prefix) / "share" / "ament_index").is_dir():
        os.environ["AMENT_PREFIX_PATH"] = sys.prefix
    return os.environ.get("AMENT_PREFIX_PATH", "")
