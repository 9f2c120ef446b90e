"""The paper's reference figures (``test/data/paper_reference.yaml``), read once for the tests.

A missing or malformed file is an error, never a silent fallback: the suite carries its data.
"""

from __future__ import annotations

from pathlib import Path

import yaml

PATH = Path(__file__).resolve().parent / "data" / "paper_reference.yaml"
REFERENCE: dict = yaml.safe_load(PATH.read_text(encoding="utf-8"))
if not isinstance(REFERENCE, dict) or "robot" not in REFERENCE:
    raise RuntimeError(f"{PATH} is not the paper's reference table")
