"""What the environments share: configuration overrides, frames, bounds."""

from __future__ import annotations

from typing import Any, List, Mapping, Optional

import numpy as np

#: Largest side, in pixels, of the frames ``render()`` returns unless told otherwise.
RENDER_SIZE = 512


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise ValueError(f"cannot pass {v!r} as a configuration value")


def overrides(set: Optional[Mapping[str, Any]]) -> List[str]:
    """``{"sim.duration_min": 120}`` as the CLI's ``--set sim.duration_min=120``."""
    return [f"{k}={toml_value(v)}" for k, v in (set or {}).items()]


def frame_px(render_mode: Optional[str], render_size: int, modes) -> int:
    """Pixels a side of the frames the core draws at each step (0: none)."""
    if render_mode is None:
        return 0
    if render_mode not in modes:
        raise ValueError(f"render_mode {render_mode!r}: known modes are {list(modes)}")
    return int(render_size)


def to_frame(raw) -> Optional[np.ndarray]:
    """The core's ``(rgb bytes, height, width)`` as an ``[h, w, 3]`` uint8 array."""
    if raw is None:
        return None
    rgb, h, w = raw
    return np.frombuffer(rgb, dtype=np.uint8).reshape(h, w, 3)
