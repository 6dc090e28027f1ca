"""Terrain laps: height profiles for the gait planner and geoms for the MuJoCo model.

A terrain is a lap of segments (flat, slope, stairs, cobbles) that repeats without end. The lap
must close (it ends at the height it starts), so moving the walker back by one lap length is an
exact symmetry of the physics; the simulator does that when the pelvis passes the lap's end.

Coordinates: x forward (m), z up (m), the walker's feet at y = +/- half hip width. Heights are
tabulated every ``RESOLUTION_M`` along each foot's line, for the left (row 0) and right (row 1) foot.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.specs import SEGMENT_KINDS, Segment, SpecError, TerrainSpec

RESOLUTION_M: Final = 0.01
"""Spacing of the tabulated height profile (m)."""
HFIELD_RESOLUTION_M: Final = 0.02
"""Spacing of heightfield samples for cobblestones (m)."""
HFIELD_HALF_WIDTH_M: Final = 0.30
"""Half width (y) of the cobblestone heightfield (m)."""
BASE_DEPTH_M: Final = 1.0
"""Terrain solids reach this far below the lowest surface (m)."""

TERRAIN_LABELS: Final = ("flat", "stairs_up", "stairs_down", "slope_up", "slope_down", "cobbles")
"""Names reported in ``info["terrain"]``, one per segment type and direction."""
INTENTS: Final = ("walk", "climb", "slope", "uneven")
"""Locomotion intents reported in ``info["intent"]``, in the order of the context one-hot."""
GAIT_MODES: Final = ("level", "stairs_up", "stairs_down", "slope_up", "slope_down")
"""Gait modes of the simulated user; cobbles are walked in the level mode."""

_LABEL_INTENT: Final = {"flat": 0, "stairs_up": 1, "stairs_down": 1, "slope_up": 2, "slope_down": 2, "cobbles": 3}


@mypyc_attr(serializable=True)
@dataclasses.dataclass(frozen=True)
class SegmentSpan:
    """A segment placed in the lap: start and end x (m), heights at both ends (m), label."""

    segment: Segment
    x0: float
    x1: float
    z0: float
    z1: float
    label: str


def _label(seg: Segment) -> str:
    if seg.kind == "stairs":
        return "stairs_up" if seg.rise_m > 0 else "stairs_down"
    if seg.kind == "slope":
        if seg.angle_deg == 0:
            return "flat"
        return "slope_up" if seg.angle_deg > 0 else "slope_down"
    return seg.kind


def _cobble_field(seg: Segment, length: float, ys: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Heights (m) of rounded stones on a jittered grid, sampled at (ys, xs); shape (len(ys), nx)."""
    rng = np.random.default_rng(seed)
    xs = np.arange(0.0, length + 1e-9, HFIELD_RESOLUTION_M)
    size = seg.stone_size_m
    nx, ny = int(np.ceil(length / size)) + 1, int(np.ceil(2 * HFIELD_HALF_WIDTH_M / size)) + 1
    cx = (np.arange(nx)[None, :] + 0.5 + rng.uniform(-0.15, 0.15, (ny, nx))) * size
    cy = (np.arange(ny)[:, None] + 0.5 + rng.uniform(-0.15, 0.15, (ny, nx))) * size - HFIELD_HALF_WIDTH_M
    h = rng.uniform(seg.stone_min_m, seg.stone_max_m, (ny, nx))
    gx: np.ndarray
    gy: np.ndarray
    gx, gy = np.meshgrid(xs, ys)
    out = np.zeros_like(gx)
    radius = 0.5 * size
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            i = np.clip(np.floor(gx / size).astype(int) + di, 0, nx - 1)
            j = np.clip(np.floor((gy + HFIELD_HALF_WIDTH_M) / size).astype(int) + dj, 0, ny - 1)
            r2 = ((gx - cx[j, i]) ** 2 + (gy - cy[j, i]) ** 2) / radius**2
            out = np.maximum(out, h[j, i] * np.sqrt(np.clip(1.0 - r2, 0.0, 1.0)))
    # Taper the ends to zero over one stone so the segment meets its neighbours flush.
    taper = np.clip(np.minimum(xs, length - xs) / size, 0.0, 1.0)
    return xs, out * taper[None, :]


@mypyc_attr(serializable=True)
class Terrain:
    """A closed lap of segments with tabulated heights along both foot lines."""

    def __init__(self, spec: TerrainSpec, foot_y_m: float) -> None:
        """Lay the segments of ``spec`` end to end; ``foot_y_m`` is the foot lines' |y| (m)."""
        self.spec = spec
        self.foot_y_m = foot_y_m
        spans: list[SegmentSpan] = []
        x = z = 0.0
        for seg in spec.segments:
            length = seg.horizontal_length_m
            if seg.kind == "slope":
                dz = length * np.tan(np.radians(seg.angle_deg))
            elif seg.kind == "stairs":
                dz = seg.steps * seg.rise_m
            else:
                dz = 0.0
            spans.append(SegmentSpan(seg, x, x + length, z, z + dz, _label(seg)))
            x, z = x + length, z + dz
        if abs(z) > 1e-6:
            raise SpecError(
                f"terrain {spec.name!r} does not close: the lap ends {z:+.3f} m from where it starts; "
                "balance every ascent with a descent"
            )
        self.spans: tuple[SegmentSpan, ...] = tuple(spans)
        self.lap_m = x
        self._seed = zlib.crc32(spec.name.encode())
        n = int(round(self.lap_m / RESOLUTION_M))
        self.xs = np.arange(n) * RESOLUTION_M
        self.heights = np.zeros((2, n))
        self._cobbles: list[tuple[SegmentSpan, np.ndarray, np.ndarray, np.ndarray]] = []
        self._span_index: np.ndarray = np.zeros(n, dtype=np.int64)
        self.kind_code: np.ndarray = np.zeros(n, dtype=np.int64)
        """Per sample: index into ``SEGMENT_KINDS`` of the segment there."""
        self.tread_m = np.zeros(n)
        """Per sample: tread depth (m) where the segment is stairs, else 0."""
        ys_feet = np.array([foot_y_m, -foot_y_m])  # left foot on +y, right foot on -y
        for k, sp in enumerate(spans):
            sel = (self.xs >= sp.x0 - 1e-9) & (self.xs < sp.x1 - 1e-9)
            self._span_index[sel] = k
            self.kind_code[sel] = SEGMENT_KINDS.index(sp.segment.kind)
            self.tread_m[sel] = sp.segment.tread_m
            u = self.xs[sel] - sp.x0
            seg = sp.segment
            if seg.kind == "stairs":
                tread = np.minimum(np.floor(u / seg.tread_m + 1e-9) + (1 if seg.rise_m > 0 else 0), seg.steps)
                self.heights[:, sel] = sp.z0 + tread * seg.rise_m
            elif seg.kind == "slope":
                self.heights[:, sel] = sp.z0 + u * (sp.z1 - sp.z0) / (sp.x1 - sp.x0)
            elif seg.kind == "cobbles":
                ys = np.arange(-HFIELD_HALF_WIDTH_M, HFIELD_HALF_WIDTH_M + 1e-9, HFIELD_RESOLUTION_M)
                hx, field = _cobble_field(seg, sp.x1 - sp.x0, ys, self._seed + k)
                self._cobbles.append((sp, hx, ys, field))
                for row, y in enumerate(ys_feet):
                    line = np.array([np.interp(y, ys, field[:, c]) for c in range(field.shape[1])])
                    self.heights[row, sel] = sp.z0 + np.interp(u, hx, line)
            else:
                self.heights[:, sel] = sp.z0
        # Python-list copies for the planner's scalar queries: indexing a list is several times faster
        # than indexing a NumPy array element by element, and gives the same float values.
        self._height_rows: tuple[list[float], list[float]] = (self.heights[0].tolist(),
                                                              self.heights[1].tolist())
        self._span_index_list: list[int] = self._span_index.tolist()
        self.kind_bytes = bytes(self.kind_code.tolist())
        """``kind_code`` as bytes, one per sample (the gait planner's scalar foothold search)."""
        self.tread_list: list[float] = self.tread_m.tolist()
        """``tread_m`` as a list of floats."""

    # ----------------------------------------------------------------- queries (periodic in x)
    def height(self, x: float, side: int) -> float:
        """Surface height (m) under foot line ``side`` (0 left, 1 right) at forward position ``x`` (m)."""
        u = (x % self.lap_m) / RESOLUTION_M
        i = int(u)
        f = u - i
        row = self._height_rows[side]
        n = len(row)
        return float(row[i % n] * (1.0 - f) + row[(i + 1) % n] * f)

    def index(self, x: np.ndarray) -> np.ndarray:
        """Sample indices of forward positions ``x`` (m), periodic."""
        return np.floor(x / RESOLUTION_M).astype(np.int64) % self.xs.size

    def index_of(self, x: float) -> int:
        """``index`` of one position ``x`` (m), in scalar arithmetic (the same value)."""
        return int(math.floor(x / RESOLUTION_M)) % len(self.kind_bytes)

    def window_spread(self, lo_m: float, hi_m: float) -> np.ndarray:
        """(2, n) spread max - min of the surface over [x + lo_m, x + hi_m] for every sample x."""
        lo, hi = int(np.floor(lo_m / RESOLUTION_M)), int(np.ceil(hi_m / RESOLUTION_M))
        pad = max(abs(lo), abs(hi)) + 1
        wrapped = np.concatenate([self.heights[:, -pad:], self.heights, self.heights[:, :pad]], axis=1)
        win = np.lib.stride_tricks.sliding_window_view(wrapped, hi - lo + 1, axis=1)
        start = pad + lo
        win = win[:, start:start + self.xs.size]
        return win.max(axis=2) - win.min(axis=2)

    def clear_of_inclines(self, clear_m: float) -> np.ndarray:
        """(samples,) bool over one lap: level ground (flat or cobbles) with no slope or stairs within
        ``clear_m`` (m) ahead or behind, the lap taken as periodic."""
        incline = np.isin(self.kind_code, [SEGMENT_KINDS.index("slope"), SEGMENT_KINDS.index("stairs")])
        reach = math.ceil(clear_m / RESOLUTION_M)
        windows = np.lib.stride_tricks.sliding_window_view(np.pad(incline, reach, mode="wrap"), 2 * reach + 1)
        return ~windows.any(axis=1)

    def max_height(self, x0: float, x1: float, side: int) -> float:
        """Highest surface (m) under foot line ``side`` on [x0, x1] (m)."""
        i0 = math.floor(x0 / RESOLUTION_M)
        i1 = max(math.ceil(x1 / RESOLUTION_M) + 1, i0 + 1)
        row = self._height_rows[side]
        n = len(row)
        if 0 <= i0 and i1 <= n:  # the usual case: no wrap-around within the window
            return float(max(row[i0:i1]))
        return float(max(row[i % n] for i in range(i0, i1)))

    def sample_at(self, x: float) -> int:
        """Index of the lap sample under forward position ``x`` (m), periodic (the scalar ``index``)."""
        return int((x % self.lap_m) / RESOLUTION_M) % len(self._span_index_list)

    def span_index_at(self, x: float) -> int:
        """Index into ``spans`` of the segment under ``x`` (m)."""
        return self._span_index_list[self.sample_at(x)]

    def span_at(self, x: float) -> SegmentSpan:
        """The segment under forward position ``x`` (m)."""
        return self.spans[self.span_index_at(x)]

    def label_at(self, x: float) -> str:
        """Terrain label (one of ``TERRAIN_LABELS``) at ``x`` (m)."""
        return self.span_at(x).label

    def intent_index_at(self, x: float) -> int:
        """Index into ``INTENTS`` of the locomotion intent at ``x`` (m)."""
        return _LABEL_INTENT[self.span_at(x).label]

    def add_to_mjcf(self, root: object, x_from: float, x_to: float) -> None:
        """Add solids covering [x_from, x_to] (m) to an ``mjcf.RootElement``, repeating the lap."""
        base = float(self.heights.min()) - BASE_DEPTH_M
        half_y = HFIELD_HALF_WIDTH_M
        first_lap = int(np.floor(x_from / self.lap_m))
        last_lap = int(np.floor(x_to / self.lap_m))
        count = 0

        def box(x0: float, x1: float, top: float) -> None:
            nonlocal count
            count += 1
            root.worldbody.add(  # type: ignore[attr-defined]
                "geom", name=f"terrain_{count}", type="box", material="ground",
                size=[0.5 * (x1 - x0), half_y, 0.5 * (top - base)],
                pos=[0.5 * (x0 + x1), 0.0, 0.5 * (top + base)],
            )

        for lap in range(first_lap, last_lap + 1):
            off = lap * self.lap_m
            for k, sp in enumerate(self.spans):
                seg = sp.segment
                a, b = sp.x0 + off, sp.x1 + off
                if b < x_from or a > x_to:
                    continue
                if seg.kind == "flat":
                    box(a, b, sp.z0)
                elif seg.kind == "stairs":
                    for s in range(seg.steps):
                        top = sp.z0 + (s + (1 if seg.rise_m > 0 else 0)) * seg.rise_m
                        box(a + s * seg.tread_m, a + (s + 1) * seg.tread_m, top)
                elif seg.kind == "slope":
                    count += 1
                    ang = np.arctan2(sp.z1 - sp.z0, sp.x1 - sp.x0)
                    half_len = 0.5 * np.hypot(sp.x1 - sp.x0, sp.z1 - sp.z0)
                    thick = 0.05
                    cx = 0.5 * (a + b) + thick * np.sin(ang)
                    cz = 0.5 * (sp.z0 + sp.z1) - thick * np.cos(ang)
                    root.worldbody.add(  # type: ignore[attr-defined]
                        "geom", name=f"terrain_{count}", type="box", material="ground",
                        size=[half_len + 0.002, half_y, thick],
                        pos=[cx, 0.0, cz], euler=[0.0, -float(ang), 0.0],
                    )
                    # a solid under the ramp so that nothing falls through its underside
                    box(a + 0.05, b - 0.05, min(sp.z0, sp.z1) - 0.02)
                else:
                    count += 1
                    cob = next(c for c in self._cobbles if c[0] is sp)
                    _, hx, ys, field = cob
                    top = max(float(field.max()), 1e-4)
                    name = f"cobbles_{count}"
                    root.asset.add(  # type: ignore[attr-defined]
                        "hfield", name=name, nrow=len(ys), ncol=len(hx),
                        size=[0.5 * (hx[-1] - hx[0]), half_y, top, sp.z0 - base],
                        elevation=(field / top).ravel().tolist(),
                    )
                    root.worldbody.add(  # type: ignore[attr-defined]
                        "geom", name=f"terrain_{count}", type="hfield", hfield=name, material="ground",
                        pos=[a + 0.5 * (hx[-1] - hx[0]), 0.0, sp.z0],
                    )
