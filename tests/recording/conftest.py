from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rec_fixtures import short_recording, synthetic_recording  # noqa: E402, F401
