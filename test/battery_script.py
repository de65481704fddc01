"""scripts/battery.py, imported for the tests: its row tools and the battery's other plants."""
from __future__ import annotations

import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / 'scripts' / 'battery.py'
_SPEC = importlib.util.spec_from_file_location('battery', _PATH)
battery = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(battery)
