"""What ``AttitudeEnv.render()`` draws: an attitude indicator with the setpoints, and the last
seconds of roll, pitch and airspeed against their setpoints.

Drawn with matplotlib's object API on an Agg canvas, built once: the axes, ticks and labels
are drawn once and kept as a background; each frame restores it and draws only what moves
(the strip charts run on time relative to now, so their axes stay still). No pyplot, no display. The env records a sample per step only when it has a
render mode, so an env without one pays nothing.
"""
from __future__ import annotations

from collections import deque

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

FRAME_PX = (640, 360)  # width, height of a frame; even numbers, as video encoders want
DPI = 80
WINDOW_S = 5.0  # the strip charts' span of recent time
HORIZON_DEG = 40.0  # pitch seen from the indicator's centre to its edge
PANELS = (("roll_deg", "roll [deg]"), ("pitch_deg", "pitch [deg]"), ("airspeed_mps", "airspeed [m/s]"))
SKY, GROUND = "#4a90d9", "#8b5a2b"


class Renderer:
    """One figure, updated each frame.

    :param dt_s: the env's step, s (the strip charts keep ``WINDOW_S / dt_s`` samples).
    :param airspeed_range_mps: the strip chart's airspeed axis.
    """

    def __init__(self, dt_s: float, airspeed_range_mps: tuple[float, float]):
        self.samples = deque(maxlen=int(round(WINDOW_S / dt_s)) + 1)  # (t_s, state 3, setpoint 3)
        self.fps = 1.0 / dt_s
        self._window = None  # human mode's matplotlib figure and image, opened at the first render
        w, h = FRAME_PX
        self.fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        self._indicator(self.fig.add_axes([0.01, 0.08, 0.4, 0.84]))
        self.axes, self.lines = [], []
        for j, (_, label) in enumerate(PANELS):
            ax = self.fig.add_axes([0.52, 0.69 - j * 0.29, 0.46, 0.25])
            state, = ax.plot([], [], color="C0", lw=1.4, label="flown")
            setpoint, = ax.plot([], [], color="black", lw=1.0, ls="--", label="setpoint")
            ax.set_ylabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            self.axes.append(ax)
            self.lines.append((state, setpoint))
        self.axes[0].set_ylim(-60, 60)
        self.axes[1].set_ylim(-30, 30)
        self.axes[2].set_ylim(airspeed_range_mps[0] - 2.0, airspeed_range_mps[1] + 2.0)
        self.axes[0].legend(loc="upper left", fontsize=7, ncol=2)
        self.axes[-1].set_xlabel("time before now [s]", fontsize=8)
        for ax in self.axes:
            ax.set_xlim(-WINDOW_S, 0.0)
        self.title = self.fig.text(0.21, 0.94, "", ha="center", fontsize=9)
        self._background = None  # the still picture, taken at the first frame

    def _indicator(self, ax) -> None:
        """The attitude indicator: a horizon (sky over ground) that turns and drops behind a fixed
        aircraft symbol; the setpoint is the dashed bar where the horizon's centre line should be."""
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
        ax.set_aspect("equal")
        ax.axis("off")
        self.sky = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, color=SKY))
        self.ground = ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, color=GROUND))
        self.horizon, = ax.plot([], [], color="white", lw=2)
        self.target, = ax.plot([], [], color="yellow", lw=2.5, ls=(0, (3, 2)))
        self.symbol = [*ax.plot([-0.5, -0.15, -0.08], [0, 0, -0.07], color="black", lw=3),  # the fixed aircraft
                       *ax.plot([0.5, 0.15, 0.08], [0, 0, -0.07], color="black", lw=3),
                       *ax.plot([0], [0], "o", color="black", ms=4)]
        clip = ax.add_patch(Polygon(_circle(0.98), closed=True, transform=ax.transData, fc="none", ec="0.2", lw=2))
        self.symbol.append(clip)  # its rim drawn over the moving horizon
        for artist in (self.sky, self.ground, self.horizon, self.target):
            artist.set_clip_path(clip)
        self.readout = ax.text(0, -1.0, "", ha="center", va="top", fontsize=8)

    def record(self, t_s: float, state: list, setpoint: list) -> None:
        """One sample: roll, pitch, airspeed (the env's first three state values) and its setpoint."""
        self.samples.append((t_s, state[0], state[1], state[2], *setpoint))

    def clear(self) -> None:
        self.samples.clear()

    def frame(self, title: str = "") -> np.ndarray:
        """The current picture, ``(height, width, 3)`` uint8."""
        data = np.array(self.samples) if self.samples else np.zeros((1, 7))
        now = data[-1]
        t = data[:, 0] - now[0]
        self.sky.set_xy(_place([[-3, 0], [3, 0], [3, 3], [-3, 3]], now[1], now[2]))
        self.ground.set_xy(_place([[-3, 0], [3, 0], [3, -3], [-3, -3]], now[1], now[2]))
        self.horizon.set_data(*_place([[-3, 0], [3, 0]], now[1], now[2]).T)
        self.target.set_data(*_bar(now[4], now[5]))
        self.readout.set_text(f"roll {now[1]:+.1f}° (sp {now[4]:+.1f})   pitch {now[2]:+.1f}° (sp {now[5]:+.1f})")
        for j, (state, setpoint) in enumerate(self.lines):
            state.set_data(t, data[:, 1 + j])
            setpoint.set_data(t, data[:, 4 + j])
            self.axes[j].set_xlim(-WINDOW_S, 0.0)
        self.title.set_text(title)
        if self._background is None:
            for artist in self._moving():
                artist.set_visible(False)
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
            for artist in self._moving():
                artist.set_visible(True)
        self.canvas.restore_region(self._background)
        for artist in self._moving():
            self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    def render(self, mode: str, title: str = ""):
        """The env's ``render()``: the frame (``rgb_array``), or None after showing it (``human``)."""
        frame = self.frame(title)
        if mode != "human":
            return frame
        import matplotlib.pyplot as plt  # a window needs pyplot's backend; only human mode touches it

        if self._window is None or not plt.fignum_exists(self._window[0].number):
            fig = plt.figure("fwexp", figsize=(frame.shape[1] / DPI, frame.shape[0] / DPI))
            ax = fig.add_axes([0, 0, 1, 1])
            ax.axis("off")
            self._window = (fig, ax.imshow(frame))
        self._window[1].set_data(frame)
        plt.pause(1.0 / self.fps)
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None

    def _moving(self) -> list:
        """What changes from frame to frame, in drawing order."""
        return [self.sky, self.ground, self.horizon, self.target, *self.symbol, self.readout, self.title,
                *(line for pair in self.lines for line in pair)]


def _bar(roll_sp_deg: float, pitch_sp_deg: float):
    """Where the horizon would lie at the setpoint: flown to it, the horizon covers the bar."""
    return _place([[-0.7, 0.0], [0.7, 0.0]], roll_sp_deg, pitch_sp_deg).T


def _place(points, roll_deg: float, pitch_deg: float) -> np.ndarray:
    """Points of the earth's frame as the aircraft sees them: dropped by pitch, and turned
    counter-clockwise by roll (a right bank raises the horizon's right end)."""
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    return (np.asarray(points, dtype=float) + [0.0, -pitch_deg / HORIZON_DEG]) @ np.array([[c, s], [-s, c]])


def _circle(r: float, n: int = 96) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[r * np.cos(a), r * np.sin(a)]
