"""The stick drawing: the geometry of the README's conventions, and the frames."""
import numpy as np
import pytest

from wheelgait.render import StickFigure


def test_points_follow_the_slope_frame_conventions():
    fig = StickFigure(a=0.5, b=0.5, phi=0.05)
    theta1, theta2 = -0.25, 0.25 + 0.5
    tip, stance_mass, hip, swing_mass, swing_tip = fig.points(theta1, theta2, hip_x=2.0)
    assert hip == pytest.approx([2.0, np.cos(theta1)], abs=1e-15)
    assert tip == pytest.approx([2.0 - np.sin(theta1), 0.0], abs=1e-15)  # on the slope
    assert np.linalg.norm(swing_tip - hip) == pytest.approx(1.0, abs=1e-15)
    assert np.linalg.norm(stance_mass - tip) == pytest.approx(0.5, abs=1e-15)
    assert np.linalg.norm(swing_mass - swing_tip) == pytest.approx(0.5, abs=1e-15)
    # At the Eq. (20) posture (θ2 = -θ1 without α offset) both tips touch the slope.
    assert fig.points(-0.25, 0.25, 0.0)[4][1] == pytest.approx(0.0, abs=1e-15)


def test_frames_are_rgb_uint8_and_follow_the_state():
    fig = StickFigure(width=200, height=150)
    a = fig.frame(-0.25, 0.25, 0.0)
    b = fig.frame(0.3, 2.5, 1.0, caption="impact")
    assert a.shape == (150, 200, 3) and a.dtype == np.uint8 and a.flags.c_contiguous
    assert (a < 100).sum() > 100  # the legs and masses are drawn dark on white
    assert not np.array_equal(a, b)
    fig.close()


def test_save_video_writes_an_animated_gif(tmp_path):
    from PIL import Image

    from wheelgait.render import save_video

    fig = StickFigure(width=160, height=120)
    frames = [fig.frame(-0.25 + 0.05 * k, 0.25 - 0.05 * k, 0.1 * k) for k in range(6)]
    path = save_video(frames, tmp_path / "gait.gif", fps=10)
    with Image.open(path) as gif:
        assert gif.size == (160, 120) and gif.n_frames == 6
        assert gif.info["duration"] == 100  # ms per frame at 10 fps
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        save_video(frames, tmp_path / "gait.avi")
    with pytest.raises(ValueError, match="one shape"):
        save_video(frames + [np.zeros((10, 10, 3), np.uint8)], tmp_path / "x.gif")


def test_progress_is_tqdm_on_a_terminal_only():
    from wheelgait.progress import progress

    items = range(3)
    assert progress(items, force=False) is items
    bar = progress(items, desc="x", force=True)
    assert list(bar) == [0, 1, 2] and type(bar).__name__ == "tqdm"
