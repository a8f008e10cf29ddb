"""The renderer: frame format, response to the state, bounded history, speed, human fallback."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from capsule_gym.envs import render
from capsule_gym.envs.render import CapsuleRenderer, show_frame
from capsule_gym.physics.params import ModelConfig

W, H = 640, 400


@pytest.fixture
def rend(cfg_a: ModelConfig) -> Iterator[CapsuleRenderer]:
    r = CapsuleRenderer(cfg_a.vehicle, width=W, height=H)
    yield r
    r.close()


def _q(**dofs: float) -> np.ndarray:
    from capsule_gym.physics.layout import DOF_NAMES

    q = np.zeros(15)
    for name, value in dofs.items():
        q[DOF_NAMES.index(name)] = value
    return q


def _frame(r: CapsuleRenderer, q: np.ndarray, t: float = 0.0, **kw: object) -> np.ndarray:
    r.push(t, q, (0.0, 0.0), **kw)  # type: ignore[arg-type]
    return r.frame()


def _changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(H, W) mask of the pixels that differ."""
    return np.any(a != b, axis=2)


def test_frame_shape_dtype(rend: CapsuleRenderer, cfg_a: ModelConfig) -> None:
    f = rend.frame()  # before any push: the vehicle at rest, an empty chart
    assert f.shape == (H, W, 3)
    assert f.dtype == np.uint8
    assert f.flags.c_contiguous
    assert 0 < f.mean() < 255
    for w, h in ((333, 217), (1280, 720)):
        r = CapsuleRenderer(cfg_a.vehicle, width=w, height=h)
        assert r.frame().shape == (h, w, 3)
        r.close()


def test_frame_is_a_copy(rend: CapsuleRenderer) -> None:
    a = _frame(rend, _q())
    keep = a.copy()
    _frame(rend, _q(z_c=0.01), t=0.01)
    np.testing.assert_array_equal(a, keep)


def test_vertical_motion_moves_side_view(rend: CapsuleRenderer) -> None:
    base = _frame(rend, _q())
    rend.reset()
    moved = _frame(rend, _q(z_c=0.01))  # 10 mm, drawn 1 m
    diff = _changed(base, moved)
    # side view: the upper half of the frame, below the status line
    side = diff[int(0.1 * H):int(0.48 * H)]
    assert side.sum() > 2000
    assert side.sum() > 0.6 * diff.sum()


def test_lateral_motion_moves_front_view_only(rend: CapsuleRenderer) -> None:
    base = _frame(rend, _q())
    rend.reset()
    moved = _frame(rend, _q(y_c=0.005, roll_c=0.002))
    diff = _changed(base, moved)
    front = diff[int(0.52 * H):, :int(0.38 * W)]
    assert front.sum() > 1000
    assert diff[int(0.1 * H):int(0.48 * H)].sum() == 0  # no lateral DOF in the side view


def test_bogie_and_guideway_inputs_change_frame(rend: CapsuleRenderer) -> None:
    base = _frame(rend, _q())
    for q, gw in (
        (_q(z_fb=0.005), None),
        (_q(pitch_rb=0.003), None),
        (_q(y_rb=0.004), None),
        (_q(), np.column_stack([0.004 * np.ones(8), np.zeros(8)])),
        (_q(), np.column_stack([np.zeros(8), 0.004 * np.ones(8)])),
    ):
        rend.reset()
        assert _changed(base, _frame(rend, q, guideway=gw)).sum() > 100


def test_status_line_and_chart_change(rend: CapsuleRenderer) -> None:
    a = _frame(rend, _q(), t=0.0)
    b = _frame(rend, _q(), t=1.0, speed_kmh=600.0)
    status = _changed(a, b)[: int(0.07 * H)]
    assert status.sum() > 0
    for k in range(100):
        rend.push(1.0 + 0.01 * (k + 1), _q(), (0.02 * np.sin(k / 5.0), 0.01))
    c = rend.frame()
    chart = _changed(b, c)[int(0.52 * H):, int(0.45 * W):]
    assert chart.sum() > 500


def test_history_bounded(cfg_a: ModelConfig) -> None:
    r = CapsuleRenderer(cfg_a.vehicle, history_s=2.0, max_samples=300)
    n = 5000  # 5 s at 1 kHz: more than history_s and more than the buffer holds
    for k in range(n):
        r.push(1e-3 * k, _q(), (1e-3 * k, -1e-3 * k))
    h = r.history()
    assert h.shape == (300, 3)
    assert np.all(np.diff(h[:, 0]) > 0)
    assert h[-1, 0] == pytest.approx(1e-3 * (n - 1))
    assert h[-1, 1] == pytest.approx(1e3 * 1e-3 * (n - 1))  # stored in mm/s^2
    assert r.frame().shape == (400, 640, 3)
    xdata = np.asarray(r._l_acc[0].get_xdata())
    assert xdata.size <= 300
    assert xdata.min() >= -2.0 and xdata.max() == 0.0
    # the chart's window: samples older than history_s are not drawn
    r2 = CapsuleRenderer(cfg_a.vehicle, history_s=1.0)
    for k in range(300):
        r2.push(0.01 * k, _q(), (0.0, 0.0))
    r2.frame()
    assert np.asarray(r2._l_acc[0].get_xdata()).min() >= -1.0
    assert len(r2.history()) == 300
    r.close()
    r2.close()


def test_time_going_back_starts_new_history(rend: CapsuleRenderer) -> None:
    for k in range(50):
        rend.push(0.01 * k, _q(), (0.1, 0.0))
    assert len(rend.history()) == 50
    rend.push(0.0, _q(), (0.0, 0.0))  # a new episode
    assert len(rend.history()) == 1
    rend.reset()
    assert len(rend.history()) == 0
    rend.frame()


def test_large_acceleration_rescales_chart(rend: CapsuleRenderer) -> None:
    rend.push(0.0, _q(), (0.001, 0.0))
    rend.frame()
    small = rend._ax_acc.get_ylim()
    rend.push(0.01, _q(), (3.0, -1.0))  # 3000 mm/s^2
    rend.frame()
    big = rend._ax_acc.get_ylim()
    assert big[1] >= 3000.0 > small[1]


def test_bad_input(rend: CapsuleRenderer, cfg_a: ModelConfig) -> None:
    with pytest.raises(ValueError, match="q"):
        rend.push(0.0, np.zeros(5), (0.0, 0.0))
    with pytest.raises(ValueError, match="guideway"):
        rend.push(0.0, np.zeros(15), (0.0, 0.0), guideway=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="carbody_acc"):
        rend.push(0.0, np.zeros(15), (0.0,))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="magnify"):
        CapsuleRenderer(cfg_a.vehicle, magnify=0.0)
    # the core's full 36-element state is accepted (displacements first)
    rend.push(0.0, np.zeros(36), (0.0, 0.0))


def test_non_finite_state_does_not_crash(rend: CapsuleRenderer) -> None:
    q = _q(z_c=np.nan, y_fb=np.inf)
    rend.push(0.0, q, (np.nan, np.inf))
    assert rend.frame().shape == (H, W, 3)
    rend.push(0.01, _q(z_c=5.0), (1e9, 0.0))  # far off the axes
    assert rend.frame().shape == (H, W, 3)


def test_close_idempotent(cfg_a: ModelConfig) -> None:
    r = CapsuleRenderer(cfg_a.vehicle)
    r.frame()
    r.close()
    r.close()
    with pytest.raises(RuntimeError):
        r.frame()


def test_png_readable(rend: CapsuleRenderer, tmp_path: Path) -> None:
    for k in range(300):
        t = 0.01 * k
        rend.push(t, _q(z_c=0.003 * np.sin(2 * t), pitch_c=5e-4, y_c=0.002, roll_c=5e-4,
                        z_fb=0.004, pitch_fb=0.002, y_rb=-0.003),
                  (0.05 * np.sin(9 * t), 0.02 * np.sin(4 * t)),
                  np.column_stack([0.003 * np.sin(np.arange(8)), 0.002 * np.ones(8)]),
                  speed_kmh=600.0)
    path = tmp_path / "frame.png"
    mpimg.imsave(path, rend.frame())
    back = mpimg.imread(path)
    assert back.shape[:2] == (H, W)


@pytest.fixture
def headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(render, "_warned_headless", False)
    monkeypatch.setattr(render, "_default_window", None)
    monkeypatch.setattr(render.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


@pytest.mark.usefixtures("headless")
def test_show_frame_headless_warns_once(rend: CapsuleRenderer) -> None:
    f = rend.frame()
    with pytest.warns(RuntimeWarning, match="no display"):
        assert show_frame(f) is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert show_frame(f) is False
        assert rend.show().shape == (H, W, 3)
    render.close_window()
    rend.close()


@pytest.mark.usefixtures("headless")
def test_show_frame_non_interactive_backend(rend: CapsuleRenderer,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.pyplot as plt

    monkeypatch.setattr(render, "display_available", lambda: True)
    monkeypatch.setattr(plt, "get_backend", lambda: "agg")
    with pytest.warns(RuntimeWarning, match="not interactive"):
        assert show_frame(rend.frame()) is False
    render.close_window()
