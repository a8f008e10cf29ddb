"""The adaptive LQG (capsule_gym.control.adaptive, .identifier): its features against
separately written statistics, the identifier's file format, and the controller against the
LQG it runs before its first design."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.adaptive import AdaptiveLQGController
from capsule_gym.control.controllers import load_gains
from capsule_gym.control.factory import controller_with_env
from capsule_gym.control.identifier import (
    IDENTIFIER_FILE,
    IDENTIFIER_WEIGHTS,
    PARAMETERS,
    FeatureMap,
    Identifier,
    draw_vector,
    fit_identifier,
    with_parameters,
)
from capsule_gym.control.lqg import LQGController
from capsule_gym.control.policy_format import shipped_policy_dir
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.variation import resolve_variation
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

KW = {"design": "A", "speed_kmh": 600.0, "observation": "sensors", "irregularity": "paper",
      "variation": "realistic", "duration_s": 0.5}


@pytest.fixture(scope="module")
def settings():  # type: ignore[no-untyped-def]
    return make_settings(**KW)


def test_parameters_round_trip_and_inertias_follow_the_mass(settings) -> None:  # type: ignore[no-untyped-def]
    draw = resolve_variation("realistic").draw(np.random.default_rng(3),
                                               settings.nominal_vehicle)
    assert with_parameters(draw, draw_vector(draw)) == draw
    theta = draw_vector(draw)
    theta[0] *= 1.1  # 10 % heavier
    theta[2] = 12345.0  # rear vertical stiffness
    new = with_parameters(draw, theta)
    assert new.carbody_mass_kg == pytest.approx(draw.carbody_mass_kg * 1.1)
    assert new.carbody_pitch_inertia_kg_m2 == pytest.approx(draw.carbody_pitch_inertia_kg_m2 * 1.1)
    assert new.secondary_vertical_stiffness_N_m == (draw.secondary_vertical_stiffness_N_m[0],
                                                    12345.0)
    assert len(theta) == len(PARAMETERS)


def test_features_are_the_window_statistics_written_out(settings) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    t = 64
    obs = rng.normal(size=(2, t, settings.sensors.size))
    act = rng.normal(size=(2, t, 6))
    fm = FeatureMap(settings)
    feats = fm(obs, act)
    assert feats.shape == (2, FeatureMap.size)
    f = settings.sensors.fields
    # the channels, written separately for vehicle 0
    o, a = obs[0], act[0]
    gv = o[:, f["gap_vertical"]].reshape(t, 4, 4).mean(-1)
    gl = o[:, f["gap_lateral"]].reshape(t, 2, 4).mean(-1)
    st = o[:, f["stroke"]]
    gap = np.hstack([gv, gl])
    ch = np.hstack([o[2:-2, f["accelerometer"]], st[2:-2], (st[4:] - st[:-4]) / 4,
                    o[2:-2, f["actuator_force"]], a[2:-2], gap[2:-2],
                    (gap[4:] - gap[:-4]) / 4])
    c = FeatureMap.n_channels
    assert np.allclose(feats[0, :c], np.log(ch.std(axis=0)))
    r = np.corrcoef(ch.T)
    iu = np.triu_indices(c, 1)
    assert np.allclose(feats[0, c:c + len(iu[0])], r[iu], atol=1e-9)
    # scale-free: a channel in other units changes its log deviation only
    obs2 = obs.copy()
    obs2[..., f["accelerometer"].start] *= 7.0
    f2 = fm(obs2, act)
    assert np.allclose(f2[:, 1:c], feats[:, 1:c])
    assert np.allclose(f2[:, 0] - feats[:, 0], np.log(7.0))
    assert np.allclose(f2[:, c:], feats[:, c:])


@pytest.mark.parametrize(("bandwidth_hz", "delay_s"), [(4.0, 0.0), (10.0, 0.0), (10.0, 0.004),
                                                       (20.0, 0.0095)])
def test_the_lag_fit_recovers_a_simulated_actuator(settings, bandwidth_hz, delay_s) -> None:  # type: ignore[no-untyped-def]
    """The window's lag fit against an actuator simulated apart: a first-order lag behind a
    held, delayed command, integrated by 2000 explicit Euler substeps per control step (not
    the fit's zero-order-hold formula); the delayed share against its closed form."""
    dt = 1.0 / settings.control_hz
    tau = 1.0 / (2.0 * np.pi * bandwidth_hz)
    rng = np.random.default_rng(5)
    t, sub = 120, 2000
    act = np.clip(rng.normal(scale=0.5, size=(1, t, 6)), -1.0, 1.0)
    force = np.zeros((t, 6))
    f = np.zeros(6)
    h = dt / sub
    for k in range(t):
        force[k] = f  # the observation at step k holds the force before action k
        prev = act[0, k - 1] if k else np.zeros(6)
        for j in range(sub):
            u = prev if j * h < delay_s else act[0, k]
            f = f + h * (u - f) / tau
    obs = np.zeros((1, t, settings.sensors.size))
    obs[0][:, settings.sensors.fields["actuator_force"]] = force
    bw, log_bw, share = FeatureMap(settings).lag_fit(obs, act)[0]
    assert bw == pytest.approx(bandwidth_hz, rel=2e-3)
    assert log_bw == pytest.approx(np.log(bw))
    alpha = np.exp(-dt / tau)
    assert share == pytest.approx((np.exp(-(dt - delay_s) / tau) - alpha) / (1 - alpha),
                                  abs=5e-3)


def test_ridge_recovers_a_linear_map_and_never_leaves_the_training_range() -> None:
    rng = np.random.default_rng(1)
    nominal = np.linspace(1.0, 2.0, len(PARAMETERS))
    x = rng.normal(size=(4000, FeatureMap.size))
    true_w = rng.normal(size=(FeatureMap.size, len(PARAMETERS))) * 0.01
    rel = x @ true_w
    ident = fit_identifier(x, nominal * (1 + rel), nominal, 300, ridge=1e-6)
    assert np.allclose(ident.relative(x[:50]), rel[:50], atol=1e-6)
    far = ident.relative(x[:5] * 100)
    assert (far <= rel.max(0) + 1e-12).all() and (far >= rel.min(0) - 1e-12).all()


@pytest.fixture(scope="module")
def saved(tmp_path_factory):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(2)
    nominal = np.ones(len(PARAMETERS))
    x = rng.normal(size=(300, FeatureMap.size))
    ident = fit_identifier(x, 1 + 0.01 * rng.normal(size=(300, len(PARAMETERS))), nominal,
                           300, hidden=(8,), epochs=2)
    folder = tmp_path_factory.mktemp("ident")
    ident.save(folder, {"kind": "test"})
    return folder, ident, x


def test_an_identifier_reads_back_as_it_was_written(saved) -> None:  # type: ignore[no-untyped-def]
    folder, ident, x = saved
    back, spec = Identifier.load(folder)
    assert spec["kind"] == "test" and back.layers == ["linear", "ELU", "linear"]
    assert np.allclose(back.relative(x[:10]), ident.relative(x[:10]), atol=1e-5)


@pytest.mark.parametrize("damage", ["weights", "format", "layer", "features"])
def test_a_changed_identifier_is_refused_in_one_line(saved, tmp_path: Path, damage: str
                                                     ) -> None:  # type: ignore[no-untyped-def]
    folder = saved[0]
    for name in (IDENTIFIER_FILE, IDENTIFIER_WEIGHTS):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    spec = json.loads((tmp_path / IDENTIFIER_FILE).read_text())
    if damage == "weights":
        blob = bytearray((tmp_path / IDENTIFIER_WEIGHTS).read_bytes())
        blob[-1] ^= 1
        (tmp_path / IDENTIFIER_WEIGHTS).write_bytes(bytes(blob))
    elif damage == "format":
        spec["format"] = "pickle"
    elif damage == "features":  # an identifier of an older feature map (before the lag fit)
        spec["features"] = FeatureMap.size - 3
    else:
        spec["layers"] = ["linear", "exec", "linear"]
    (tmp_path / IDENTIFIER_FILE).write_text(json.dumps(spec))
    with pytest.raises(ConfigError) as e:
        Identifier.load(tmp_path)
    assert "\n" not in str(e.value) and str(tmp_path) in str(e.value)
    if damage == "features":
        assert f"written for {FeatureMap.size - 3} features" in str(e.value)


@pytest.mark.parametrize("phase", ["robust", "nominal"])
def test_before_its_first_design_it_is_its_identification_lqg(settings, saved, phase: str
                                                               ) -> None:  # type: ignore[no-untyped-def]
    """Until its first design step it commands what the robust LQG (or the design family on
    the nominal vehicle) commands alone, to the last digit; then it designs once per
    vehicle."""
    g = load_gains("A")
    ident = saved[1]
    ident = Identifier(ident.t, ident.layers, draw_vector(settings.nominal_vehicle), 20)
    robust = g.robust_lqg if phase == "robust" else None
    ctl = AdaptiveLQGController(settings, ident, robust, g.lqg, [20])
    ref = (LQGController.robust(settings, g.robust_lqg) if phase == "robust"
           else LQGController(settings, g.lqg))
    venv = CapsuleEDSVectorEnv(num_envs=2, **KW)
    obs, _ = venv.reset(seed=[5, 6])
    ctl.reset(2)
    ref.reset(2)
    for k in range(30):
        a = ctl.act(obs)
        if k < 20:  # the identification phase: robust_lqg's commands to the last digit
            assert np.array_equal(a, ref.act(obs))
        else:
            assert ctl.design[0] is not None and ctl.designs_made == 2
        obs, *_ = venv.step(a)
    with pytest.raises(ConfigError, match="design_steps"):
        AdaptiveLQGController(settings, ident, g.robust_lqg, g.lqg, [30])


def test_each_window_is_read_by_its_stage_and_the_estimate_is_their_mean(settings) -> None:  # type: ignore[no-untyped-def]
    """Two identifiers that each say one constant vehicle: the first window is read by the
    first, every later one by the second, and the estimate is the mean of the windows'."""
    g = load_gains("A")
    nominal = draw_vector(settings.nominal_vehicle)
    p, f = len(PARAMETERS), FeatureMap.size

    def constant(rel: float) -> Identifier:
        t = {"x_mean": np.zeros(f), "x_scale": np.ones(f), "y_mean": np.full(p, rel),
             "y_scale": np.ones(p), "lo": np.full(p, -1.0), "hi": np.full(p, 1.0),
             "w0": np.zeros((p, f)), "b0": np.zeros(p)}
        return Identifier(t, ["linear"], nominal, 10)

    ctl = AdaptiveLQGController(settings, [constant(0.1), constant(-0.05)], g.robust_lqg,
                                g.lqg, [10, 30])
    venv = CapsuleEDSVectorEnv(num_envs=1, **KW)
    obs, _ = venv.reset(seed=[3])
    ctl.reset(1)
    for _ in range(30):
        obs, *_ = venv.step(ctl.act(obs))
    # windows: +10 %, then -5 % twice: mean +0 %
    assert np.allclose(ctl.estimate(0), nominal * (1 + (0.1 - 0.05 - 0.05) / 3))
    assert ctl.designs_made == 2


@pytest.mark.parametrize("name", ["adaptive_lqg", "adaptive_preview_lqg"])
@pytest.mark.parametrize("design", ["A", "B", "C"])
def test_the_shipped_adaptive_lqg_loads_by_name_and_runs(design: str, name: str) -> None:
    ctl, kw = controller_with_env(name, {**KW, "design": design}, shipped_policy_dir())
    want = "sensors_preview" if "preview" in name else "sensors"
    assert isinstance(ctl, AdaptiveLQGController) and kw["observation"] == want
    assert ctl.name == name
    venv = CapsuleEDSVectorEnv(num_envs=1, **kw)
    obs, _ = venv.reset(seed=[7])
    ctl.reset(1)
    for _ in range(5):
        a = ctl.act(obs)
        assert a.shape == (1, 6) and np.isfinite(a).all()
        obs, *_ = venv.step(a)


@pytest.mark.parametrize("edit", [
    ("design_steps", "300"), ("identifiers", ["../../etc/passwd"]), ("identify_weights", "robust"),
    ("preview", "yes"), ("design_weights", {"stroke_weight": -1.0}),
])
def test_a_policy_folder_with_a_bad_adaptive_record_is_refused_in_one_line(
        tmp_path: Path, edit: tuple[str, object]) -> None:
    import shutil

    from capsule_gym.control.adaptive import load_adaptive

    src = shipped_policy_dir() / "A_adaptive"
    folder = tmp_path / "A_adaptive"
    shutil.copytree(src, folder)
    meta = json.loads((folder / "meta.json").read_text())
    key, value = edit
    meta["adaptive"][key] = value
    (folder / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError) as e:
        load_adaptive(folder, make_settings(**{**KW, "variation": "none"}))
    assert "\n" not in str(e.value) and key in str(e.value)


def test_a_shipped_adaptive_lqg_refuses_another_design_or_observation() -> None:
    from capsule_gym.control.adaptive import load_adaptive

    folder = shipped_policy_dir() / "A_adaptive"
    for kw, word in (({"design": "B"}, "design"), ({"observation": "sensors_preview"},
                                                    "observation")):
        with pytest.raises(ConfigError) as e:
            load_adaptive(folder, make_settings(**{**KW, "variation": "none", **kw}))
        assert "\n" not in str(e.value) and word in str(e.value)
