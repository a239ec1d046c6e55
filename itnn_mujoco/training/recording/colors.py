"""Colours of the recording: iterations from dim to bright, the heat maps' scale."""

from __future__ import annotations

import numpy as np

__all__ = ["colormap", "iteration_color"]

_VIRIDIS = (  # matplotlib's viridis at 0, 1/8, …, 1
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
)
_RAMPS = {  # dim → bright, so that the latest iterations stand out on the dark plots
    "red": ((110, 30, 30), (255, 70, 70)),
    "blue": ((30, 50, 110), (90, 170, 255)),
    "green": ((25, 80, 35), (90, 235, 120)),
}


def iteration_color(i: int, total: int | None, ramp: str = "viridis") -> tuple[int, int, int]:
    """RGB colour of iteration ``i``: dim for early iterations, bright for late ones.

    ``ramp`` is ``"viridis"`` (joint traces, torques) or ``"red"``, ``"blue"``,
    ``"green"`` (quantities drawn in one view). ``total`` (the planned number
    of iterations) spreads the ramp over the run; without it the ramp
    saturates smoothly, ``i / (i + 10)``.
    """
    s = i / max(total - 1, 1) if total else i / (i + 10.0)
    s = min(max(s, 0.0), 1.0)
    if ramp == "viridis":
        x = (0.2 + 0.8 * s) * (len(_VIRIDIS) - 1)  # the darkest fifth is lost on black
        k = min(int(x), len(_VIRIDIS) - 2)
        a, b, f = _VIRIDIS[k], _VIRIDIS[k + 1], x - k
    else:
        (a, b), f = _RAMPS[ramp], s
    return tuple(round(u + f * (v - u)) for u, v in zip(a, b, strict=True))  # type: ignore[return-value]


_LUT = np.asarray(_VIRIDIS, dtype=np.float64)  # (9, 3)


def colormap(s: np.ndarray) -> np.ndarray:
    """Viridis RGB (…, 3) uint8 of ``s`` in [0, 1] (clipped), linear between the knots."""
    x = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0) * (len(_LUT) - 1)
    k = np.minimum(x.astype(int), len(_LUT) - 2)
    f = (x - k)[..., None]
    return np.rint(_LUT[k] + f * (_LUT[k + 1] - _LUT[k])).astype(np.uint8)
