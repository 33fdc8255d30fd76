"""A stick drawing of the compass biped on its slope, as an RGB array (matplotlib, Agg backend).

Geometry (README "Conventions"): the slope frame has X downhill and Z along the slope normal;
angles are from the slope normal; the stance tip is at (x_tip, 0), the hip at
tip + r (sin θ1, cos θ1), the swing tip at hip - r (sin θ2, cos θ2), each leg's mass a from its
tip (r = a + b). The slope is drawn tilted by φ, downhill to the right; the view follows the hip.
"""
import numpy as np

_COLORS = {"slope": "#8c6d46", "stance": "#1f4e9c", "swing": "#c0392b", "mass": "#222222"}


class StickFigure:
    """Draws frames of `width` x `height` pixels for legs of a, b [m] on a slope of φ [rad]."""

    def __init__(self, a=0.5, b=0.5, phi=0.05, width=480, height=360):
        try:
            import matplotlib
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError as error:  # pragma: no cover - matplotlib is a dependency of render
            raise ImportError("render_mode='rgb_array' needs matplotlib (Debian: "
                              "python3-matplotlib; pip: wheelgait[render])") from error
        del matplotlib
        self.width, self.height = int(width), int(height)
        self._figure = Figure(figsize=(self.width / 100, self.height / 100), dpi=100)
        self._canvas = FigureCanvasAgg(self._figure)
        self._axes = self._figure.add_axes([0, 0, 1, 1])
        self._axes.set_axis_off()
        self._axes.set_aspect("equal")
        (self._slope,) = self._axes.plot([], [], color=_COLORS["slope"], lw=2)
        (self._stance,) = self._axes.plot([], [], color=_COLORS["stance"], lw=3,
                                          solid_capstyle="round")
        (self._swing,) = self._axes.plot([], [], color=_COLORS["swing"], lw=3,
                                         solid_capstyle="round")
        (self._masses,) = self._axes.plot([], [], "o", color=_COLORS["mass"], ms=5)
        (self._hip,) = self._axes.plot([], [], "o", color=_COLORS["mass"], ms=10)
        self._text = self._axes.text(0.02, 0.95, "", transform=self._axes.transAxes, fontsize=9,
                                     va="top", family="monospace")
        self.set_geometry(a, b, phi)

    def set_geometry(self, a, b, phi):
        self.a, self.b, self.phi = float(a), float(b), float(phi)
        self.r = self.a + self.b
        c, s = np.cos(self.phi), np.sin(self.phi)
        self._rotation = np.array([[c, s], [-s, c]])  # slope frame -> world, downhill to the right

    def points(self, theta1, theta2, hip_x):
        """Slope-frame points (tip, stance mass, hip, swing mass, swing tip) as a 5 x 2 array."""
        r, a = self.r, self.a
        hip = np.array([hip_x, r * np.cos(theta1)])
        tip = hip - r * np.array([np.sin(theta1), np.cos(theta1)])
        stance_mass = tip + a * np.array([np.sin(theta1), np.cos(theta1)])
        swing_tip = hip - r * np.array([np.sin(theta2), np.cos(theta2)])
        swing_mass = swing_tip + a * np.array([np.sin(theta2), np.cos(theta2)])
        return np.array([tip, stance_mass, hip, swing_mass, swing_tip])

    def frame(self, theta1, theta2, hip_x=0.0, caption=""):
        """An RGB frame, uint8 of shape (height, width, 3)."""
        world = self.points(theta1, theta2, hip_x) @ self._rotation.T
        hip = world[2]
        span = 1.6 * self.r
        aspect = self.width / self.height
        self._axes.set_xlim(hip[0] - span * aspect, hip[0] + span * aspect)
        self._axes.set_ylim(hip[1] - 1.4 * span, hip[1] + 0.6 * span)
        ground = np.array([[hip_x - 4 * self.r, 0.0], [hip_x + 4 * self.r, 0.0]]) @ self._rotation.T
        self._slope.set_data(ground[:, 0], ground[:, 1])
        self._stance.set_data(world[[0, 2], 0], world[[0, 2], 1])
        self._swing.set_data(world[[2, 4], 0], world[[2, 4], 1])
        self._masses.set_data(world[[1, 3], 0], world[[1, 3], 1])
        self._hip.set_data([hip[0]], [hip[1]])
        self._text.set_text(caption)
        self._canvas.draw()
        rgba = np.asarray(self._canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[:, :, :3])

    def close(self):
        self._figure.clear()


def save_video(frames, path, fps=30):
    """Writes RGB frames (uint8 arrays of one shape (height, width, 3), e.g. from render())
    as an animated GIF (path ending in .gif: Pillow, which matplotlib needs anyway) or an MP4
    (.mp4: ffmpeg on PATH), through matplotlib's animation writers. Returns the path."""
    import pathlib

    from matplotlib import animation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError("save_video: no frames")
    shape = frames[0].shape
    if len(shape) != 3 or shape[2] != 3 or any(f.shape != shape for f in frames):
        raise ValueError("save_video: frames must be (height, width, 3) arrays of one shape, "
                         "got %s" % sorted({f.shape for f in frames}))
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    elif suffix == ".mp4":
        if not animation.FFMpegWriter.isAvailable():
            raise RuntimeError("save_video: an .mp4 needs ffmpeg on PATH (Debian: apt-get "
                               "install ffmpeg); write a .gif instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        raise ValueError("save_video: %s: the path must end in .gif or .mp4" % path)
    height, width = shape[:2]
    figure = Figure(figsize=(width / 100, height / 100), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_axes([0, 0, 1, 1])
    axes.set_axis_off()
    image = axes.imshow(frames[0], interpolation="nearest")
    with writer.saving(figure, str(path), dpi=100):
        for f in frames:
            image.set_data(f)
            writer.grab_frame()
    return path
