"""Forward progress of the walker: is the simulated user still getting somewhere?

A walker can stop without falling: the guide holds the pelvis up, the feet keep stepping, and the
centre of mass advances a few centimetres a second. No fall is reported, and the metabolic rate of
standing is lower than that of walking, so a controller that stalls its user could look good on
effort alone. A *stall* is therefore a ground-truth quantity in its own right: a ``STALL_WINDOW_S``
window in which the CoM advances slower than ``MIN_WINDOW_SPEED_MPS``.

The two constants are set from zero-torque walking (``benchmarks/guide_catch.py``: nine users x five
terrains x three seeds, 40 s each, on the simulator of 2026-12-16): the slowest 10 s window of any run
is 0.21 m/s (a heavy tall user at the top of the course's stairs, whose 30 s mean is about 0.4 m/s),
and the slowest stairs window 0.40 m/s. A user that stalled on the slope before the early-strike rule
(2026-12-16) advanced 0.08 m/s for 50 s. 0.2 m/s over 30 s lies between the two.

``StallMonitor`` follows one session step by step (for ``info["stalled"]``); ``window_speeds`` reduces a
recorded CoM track to its complete non-overlapping windows (for session metrics). Both read the same
constants.
"""

from __future__ import annotations

from collections import deque
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

STALL_WINDOW_S: Final = 30.0
"""Length (s) of the window over which forward progress is judged."""
MIN_WINDOW_SPEED_MPS: Final = 0.2
"""Mean forward CoM speed (m/s) below which a window is a stall. The slowest zero-torque stairs
window is 0.40 m/s, the slowest 10 s window on the course 0.21 m/s (module docstring)."""


def window_speeds(com_x: np.ndarray, dt: float, window_s: float = STALL_WINDOW_S) -> np.ndarray:
    """Mean forward speed (m/s) of each complete, non-overlapping window of a CoM track.

    Args:
        com_x: Forward CoM position (m) at a fixed sampling interval, shape ``(T,)``, continuous across
            laps (the simulator's ``com`` adds the lap offset).
        dt: Sampling interval (s), positive.
        window_s: Window length (s), at least one sample interval.

    Returns:
        Shape ``(T // n,)`` with ``n = round(window_s / dt)`` samples per window: window ``k`` is
        ``(com_x[(k+1) n] - com_x[k n]) / window_s``, reading the sample that starts the next window
        (so ``T // n`` windows need ``T // n * n + 1`` samples; the last window is dropped if that one is
        missing). Empty when the track is shorter than one window.

    Raises:
        ValueError: ``dt`` or ``window_s`` not positive and finite, ``window_s < dt``, ``com_x`` not
            one-dimensional or not finite.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite; got {dt}")
    if not (np.isfinite(window_s) and window_s >= dt):
        raise ValueError(f"window_s must be finite and at least dt ({dt} s); got {window_s}")
    x = np.asarray(com_x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"com_x must be one-dimensional; got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"com_x must be finite; first bad sample at index {int(np.flatnonzero(~np.isfinite(x))[0])}")
    n = round(window_s / dt)
    starts = np.arange(0, x.size - n, n)
    return (x[starts + n] - x[starts]) / (n * dt)


@mypyc_attr(serializable=True)
class StallMonitor:
    """Sliding-window stall detector for one session, fed the CoM once per control step.

    ``update(x)`` returns True while the last ``window_s`` seconds advanced the CoM less than
    ``min_speed_mps * window_s`` metres; False until a full window has been seen.
    """

    def __init__(self, dt: float, window_s: float = STALL_WINDOW_S,
                 min_speed_mps: float = MIN_WINDOW_SPEED_MPS) -> None:
        if not (np.isfinite(dt) and dt > 0 and np.isfinite(window_s) and window_s >= dt):
            raise ValueError(f"need 0 < dt <= window_s, both finite; got dt {dt}, window_s {window_s}")
        self.min_advance_m = float(min_speed_mps) * float(window_s)
        self._track: deque[float] = deque(maxlen=round(window_s / dt) + 1)

    def reset(self, x: float) -> None:
        """Start a new session at forward position ``x`` (m)."""
        self._track.clear()
        self._track.append(float(x))

    def update(self, x: float) -> bool:
        """Add the CoM forward position (m) of one control step; True while the session is stalled."""
        self._track.append(float(x))
        if len(self._track) < self._track.maxlen:  # type: ignore[operator]
            return False
        return self._track[-1] - self._track[0] < self.min_advance_m


__all__ = ["MIN_WINDOW_SPEED_MPS", "STALL_WINDOW_S", "StallMonitor", "window_speeds"]
