"""Config and env-argument validation (issue 11): one-line errors naming the argument,
before any work; numpy scalars accepted; episode length exact; the work bounded."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import capsule_gym  # noqa: F401
from capsule_gym import ENV_ID
from capsule_gym.config import ConfigError, load_yaml
from capsule_gym.envs.settings import make_settings
from capsule_gym.physics.params import load_model_config
from capsule_gym.studies.simulate import simulate

NAN, INF = float("nan"), float("inf")
FAST: dict[str, Any] = {"duration_s": 0.05, "coil_ripple": False}


def one_line(exc: BaseException) -> str:
    msg = str(exc)
    assert "\n" not in msg, msg
    return msg


BAD_ENV: list[tuple[dict[str, Any], str]] = [
    ({"config": {"vehicle": 5}}, "config.vehicle: expected a mapping"),
    ({"config": {"vehicle": []}}, "config.vehicle: expected a mapping"),
    ({"config": {"env": "x"}}, "config.env: expected a mapping"),
    ({"config": 5}, "config: expected a YAML path or a mapping"),
    ({"config": {"design": {"lev_p0": NAN}}}, "design.lev_p0: must be a finite number"),
    ({"config": {"design": {"guid_p2": INF}}}, "design.guid_p2: must be a finite number"),
    ({"config": {"vehicle": {"magnet_x_m": [0.0, NAN, 1.0, 2.0]}}},
     "vehicle.magnet_x_m[1]: must be a finite number"),
    ({"config": {"vehicle": {"magnet_x_m": [-9.0, -1.0, 1.0, 9.0]}}},
     "vehicle.magnet_x_m: each |x| must be < bogie_spacing_m / 2"),
    ({"config": {"vehicle": {"carbody_mass_kg": -1.0}}}, "vehicle.carbody_mass_kg: must be a "
                                                         "positive finite number"),
    ({"config": {"vehicle": {"magnet_height_m": INF}}}, "vehicle.magnet_height_m"),
    ({"config": {"simulation": {"output_hz": NAN}}}, "simulation.output_hz"),
    ({"config": {"env": {"reward": {"floor_points_m": [[0.0, NAN, 0.0]]}}}},
     "env.reward.floor_points_m[0][1]: must be a finite number"),
    ({"config": {"env": {"actuator": {"bandwidth_hz": 1e4}}}}, "env.actuator.bandwidth_hz"),
    ({"speed_kmh": [300, "abc"]}, "speed_kmh[1]: expected a number in km/h, got 'abc'"),
    ({"speed_kmh": [300, 1e6]}, "speed_kmh[1]: 1e+06 km/h is above"),
    ({"speed_kmh": "fast"}, "speed_kmh: expected a number in km/h"),
    ({"duration_s": 0.015}, "duration_s: 0.015 s is 1.5 intervals of 1/control_hz"),
    ({"control_hz": 33.33, "duration_s": 30.0}, "duration_s: 30 s is 999.9 intervals"),
    ({"control_hz": 0.005, "duration_s": 200.0},
     "the limit is simulation.max_substeps_per_interval"),
    ({"duration_s": 1e9}, "duration_s: 1e+09 s needs"),
    ({"config": {"simulation": {"max_step_s": 1e-9}}, "coil_ripple": False},
     "simulation.max_step_s=1e-09"),
    ({"config": {"simulation": {"points_per_ripple_period": 10**9,
                                "ripple_integration": "resolved"}}, "coil_ripple": True},
     "points_per_ripple_period=1000000000"),
    ({"config": {"simulation": {"profile_dx_m": 1e-6}}}, "simulation.max_track_samples"),
    ({"config": {"simulation": {"profile_dx_m": 1.0}}}, "simulation.profile_dx_m: 1 m does "
                                                        "not resolve"),
    ({"irregularity": {"preset": "fra6", "wavelength_max_m": 1e9}},
     "simulation.max_track_samples"),
    ({"coil_ripple": "yes"}, "coil_ripple: expected true or false"),
    ({"control": 3}, "control: 3 is not allowed"),
    ({"observation": ["full"]}, "observation: ['full'] is not allowed"),
    ({"design": ["A"]}, "design: ['A'] is not a design"),
]


@pytest.mark.parametrize("kwargs,message", BAD_ENV, ids=[m[:40] for _, m in BAD_ENV])
def test_bad_env_argument_is_one_clear_line(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as ei:
        gym.make(ENV_ID, **{**FAST, **kwargs})
    assert message in one_line(ei.value)


def test_render_mode_and_max_episode_steps_and_action() -> None:
    with pytest.raises(ValueError) as ei:
        gym.make(ENV_ID, render_mode=5, **FAST)
    assert "render_mode: 5 is not allowed" in one_line(ei.value)
    with pytest.raises(ValueError) as ei:
        gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=0, **FAST)
    assert "max_episode_steps: must be a positive integer" in one_line(ei.value)
    env = gym.make(ENV_ID, **FAST)
    env.reset(seed=0)
    for bad in ("abc", ["a"] * 6, {"x": 1}):
        with pytest.raises(ValueError) as ei:
            env.step(bad)
        assert one_line(ei.value).startswith("action: ")


def test_max_episode_steps_caps_exactly() -> None:
    venv = gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=3, **FAST)
    venv.reset(seed=0)
    trs = [venv.step(np.zeros((2, 6)))[3].all() for _ in range(3)]
    assert trs == [False, False, True]
    # a cap above the episode length leaves it alone
    venv = gym.make_vec(ENV_ID, num_envs=1, max_episode_steps=np.int64(50), **FAST)
    assert venv.unwrapped.settings.episode_steps == 5


@pytest.mark.parametrize("speed", [np.int64(600), np.float32(600), np.float64(600),
                                   np.array(600.0)])
def test_numpy_scalars_are_accepted_and_equal_python_numbers(speed: Any) -> None:
    ref = gym.make(ENV_ID, speed_kmh=600.0, **FAST)
    env = gym.make(ENV_ID, speed_kmh=speed, duration_s=np.float32(0.05),
                   control_hz=np.int64(100), coil_ripple=np.bool_(False))
    o1, _ = ref.reset(seed=3)
    o2, _ = env.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    a = np.full(6, 0.3)
    np.testing.assert_array_equal(ref.step(a)[0], env.step(a)[0])
    st = make_settings(speed_kmh=np.array([300, 700], dtype=np.int32), **FAST)
    assert st.speed_kmh == (300.0, 700.0)


def test_numpy_scalars_in_configs() -> None:
    cfg = load_model_config("A", {"vehicle": {"bogie_mass_kg": np.float32(6000.0)},
                                  "simulation": {"points_per_ripple_period": np.int64(20)}})
    assert cfg.vehicle.bogie_mass_kg == 6000.0
    assert cfg.simulation.points_per_ripple_period == 20
    assert type(cfg.simulation.points_per_ripple_period) is int


def test_episode_length_is_exact_within_tolerance() -> None:
    # 0.07 * 100 = 7.000000000000001: a whole number to 1e-9, accepted as 7 intervals
    assert make_settings(duration_s=0.07, coil_ripple=False).episode_steps == 7
    # 1/3 s at 30 Hz: 10 intervals
    assert make_settings(duration_s=1 / 3, control_hz=30.0).episode_steps == 10


def test_simulate_bounds_and_whole_intervals() -> None:
    with pytest.raises(ConfigError) as ei:
        simulate("A", 600.0, 1e9)
    assert "duration_s" in one_line(ei.value)
    with pytest.raises(ConfigError) as ei:
        simulate("A", 600.0, 1.0, config={"simulation": {"output_hz": 1e7}})
    assert "simulation.max_record_samples" in one_line(ei.value)
    with pytest.raises(ConfigError) as ei:
        simulate("A", 600.0, 3000.0, config={"simulation": {"max_record_samples": 1000}})
    assert "simulation.max_record_samples=1000" in one_line(ei.value)
    with pytest.raises(ConfigError) as ei:
        simulate("A", 600.0, 0.015)
    assert "whole number of intervals" in one_line(ei.value)


def test_bounds_are_parameters_in_the_config() -> None:
    from capsule_gym.config import config_dir

    sim = load_yaml(config_dir() / "simulation.yaml")
    cfg = load_model_config("A")
    for key in ("max_substeps_per_interval", "max_substeps_per_run", "max_track_samples",
                "max_record_samples"):
        assert getattr(cfg.simulation, key) == sim[key]
    # the shipped default episode is well inside them (design A at the top speed)
    st = make_settings(speed_kmh=1000.0)
    from capsule_gym.physics.model import step_plan

    plan = step_plan(st.model, 1000.0, 0.01)
    assert plan.substeps * 100 < cfg.simulation.max_substeps_per_interval
    assert plan.substeps * st.episode_steps * 100 < cfg.simulation.max_substeps_per_run


def test_int_fields_reject_fractions_and_bools() -> None:
    for bad in (16.5, True, "16"):
        with pytest.raises(ConfigError, match="simulation.points_per_ripple_period: expected "
                                              "an integer"):
            load_model_config("A", {"simulation": {"points_per_ripple_period": bad}})


def test_no_dataclass_default_contradicts_the_shipped_yaml() -> None:
    """A parameter the shipped YAML states must not have a different dataclass default (the
    YAML is loaded under every override, so such a default is a second statement that only a
    hand-written file missing the key would meet; ``ripple_integration`` had ``resolved``
    there against ``smooth`` in simulation.yaml)."""
    import dataclasses

    from capsule_gym.config import config_dir
    from capsule_gym.control.controllers import LQRWeights
    from capsule_gym.control.skyhook import SkyhookGains
    from capsule_gym.physics.params import DesignParams, SimulationParams, VehicleParams

    root = config_dir()
    gains = load_yaml(root / "controllers.yaml")
    designs = load_yaml(root / "designs.yaml")
    cases: list[tuple[type, dict[str, Any], str]] = [
        (SimulationParams, load_yaml(root / "simulation.yaml"), "simulation.yaml"),
        (VehicleParams, load_yaml(root / "vehicle.yaml"), "vehicle.yaml")]
    for d in ("A", "B", "C"):
        cases += [(DesignParams, designs[d], f"designs.yaml {d}"),
                  (SkyhookGains, gains[d]["skyhook"], f"controllers.yaml {d}.skyhook"),
                  (LQRWeights, gains[d]["lqr"], f"controllers.yaml {d}.lqr")]
    checked = 0
    for cls, data, where in cases:
        for f in dataclasses.fields(cls):
            if f.default in (dataclasses.MISSING, None) or f.name not in data:
                continue  # required, optional (None: absent) or not stated in the file
            got = list(f.default) if isinstance(f.default, tuple) else f.default  # YAML: list
            assert got == data[f.name], (where, f.name, f.default, data[f.name])
            checked += 1
    assert checked >= 6  # the skyhook's highpass_hz and cancel_passive in each design


def test_load_yaml_parses_a_file_once_and_hands_out_copies(tmp_path: Path) -> None:
    """A file is read again when it changes, every caller gets its own copy (a caller that
    edits what it got does not change the next caller's), and bad YAML is one line."""
    import time

    f = tmp_path / "x.yaml"
    f.write_text("a: {b: 1.0e-3, c: [1, 2]}\n")
    first = load_yaml(f)
    first["a"]["c"].append(3)
    assert load_yaml(f) == {"a": {"b": 0.001, "c": [1, 2]}}
    time.sleep(0.01)
    f.write_text("a: {b: 2, c: []}\n")  # another content (and mtime)
    assert load_yaml(f) == {"a": {"b": 2, "c": []}}
    f.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"x.yaml: malformed YAML at line \d+$"):
        load_yaml(f)


# ------------------------------------------------------------------ integers beyond float
#: 10**400: YAML, JSON and Python read it as an exact int, which no float holds (the largest
#: finite double is ~1.8e308, IEEE 754), so ``float()`` of it raises OverflowError
HUGE = 10 ** 400
HUGE_CASES: list[tuple[dict[str, Any], str]] = [
    ({"speed_kmh": HUGE}, "speed_kmh"),
    ({"speed_kmh": [300.0, HUGE]}, "speed_kmh[1]"),
    ({"speed_kmh": -HUGE}, "speed_kmh"),
    ({"duration_s": HUGE}, "duration_s"),
    ({"control_hz": HUGE}, "control_hz"),
    ({"variation": {"payload": HUGE}}, "variation.payload"),
    ({"variation": {"gap_bias_m": [0.0, HUGE]}}, "variation.gap_bias_m"),
    ({"irregularity": {"preset": "fra6", "vertical_scale": HUGE}}, "irregularity.vertical_scale"),
    ({"config": {"vehicle": {"carbody_mass_kg": HUGE}}}, "vehicle.carbody_mass_kg"),
    ({"config": {"vehicle": {"magnet_x_m": [0.0, HUGE, 1.0, 2.0]}}}, "vehicle.magnet_x_m[1]"),
    ({"config": {"simulation": {"points_per_ripple_period": HUGE}}},
     "simulation.points_per_ripple_period"),
    ({"config": {"env": {"reward": {"force_weight": HUGE}}}}, "env.reward.force_weight"),
    ({"config": {"env": {"reward": {"floor_points_m": [[0.0, 0.0, HUGE]]}}}},
     "env.reward.floor_points_m[0][2]"),
    ({"design": 10 ** 5000}, "design"),  # too long even to print (Python's 4300 digits)
]


@pytest.mark.parametrize("kwargs,field", HUGE_CASES, ids=[f for _, f in HUGE_CASES])
def test_an_integer_beyond_float_range_is_one_line_naming_the_field(kwargs: dict[str, Any],
                                                                     field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        gym.make(ENV_ID, **{**FAST, **kwargs})
    msg = one_line(exc.value)
    assert msg.startswith(f"{field}:"), msg
    assert len(msg) < 400 and ("float range" in msg or "out of range" in msg
                               or "not a design" in msg), msg


def test_huge_integers_in_yaml_files_are_one_line(tmp_path: Path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("vehicle:\n  carbody_mass_kg: 1" + "0" * 400 + "\n")
    with pytest.raises(ConfigError, match=r"^vehicle.carbody_mass_kg: an integer of about 401 "
                                          r"digits is beyond the float range"):
        make_settings(config=str(f), **FAST)
    f.write_text("vehicle:\n  carbody_mass_kg: 1" + "0" * 5000 + "\n")  # past int-str limit
    with pytest.raises(ConfigError, match=r"c.yaml: malformed YAML \(an integer too long"):
        load_yaml(f)


def test_load_yaml_sees_a_same_size_rewrite_that_keeps_the_timestamp(tmp_path: Path) -> None:
    """The cache follows the bytes, not (path, mtime, size): a rewrite of the same length
    whose modification time is put back (``touch -r``, ``cp -p``, ``rsync -t``, or any
    rewrite within a 1-second timestamp resolution) gives the new values."""
    import os

    f = tmp_path / "vehicle.yaml"
    f.write_text("vehicle: {carbody_mass_kg: 17000.0}\n")
    assert load_yaml(f)["vehicle"]["carbody_mass_kg"] == 17000.0
    st = f.stat()
    f.write_text("vehicle: {carbody_mass_kg: 19000.0}\n")  # the same size
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert f.stat().st_size == st.st_size and f.stat().st_mtime_ns == st.st_mtime_ns
    assert load_yaml(f)["vehicle"]["carbody_mass_kg"] == 19000.0


def test_load_yaml_cache_is_bounded(tmp_path: Path) -> None:
    """2000 rewrites of one file (2000 contents) leave at most PARSED_CACHE_SIZE parses in
    the cache, and the newest content is the one read."""
    from capsule_gym import config

    f = tmp_path / "x.yaml"
    for k in range(2000):
        f.write_text(f"a: {k}\n")
        assert load_yaml(f) == {"a": k}
    assert 0 < len(config._PARSED) <= 64
    assert config.PARSED_CACHE_SIZE == 64


@pytest.mark.parametrize("field, value", [("comfort_knee_m_s2", 1.7746024014208697e211),
                                          ("comfort_knee_m_s2", 1e-300),
                                          ("acc_max_m_s2", 1e200)])
def test_reward_accelerations_out_of_any_physical_range_are_refused(field: str, value: float
                                                                    ) -> None:
    """A reward knee or cap whose square overflows (the fuzz test's seed 2616257814 drew a
    knee of 1.8e211: an OverflowError from inside the reward) is one line naming the field
    and the range, before any env is built."""
    with pytest.raises(ConfigError) as e:
        gym.make(ENV_ID, config={"env": {"reward": {field: value}}})
    msg = str(e.value)
    assert "\n" not in msg and field in msg and "100" in msg


def test_a_levitation_fit_that_lifts_nothing_is_one_line() -> None:
    """A positive lev_p0 so small that the fit's peak force underflows to 0 N (the fuzz
    test's seed 2840266190: 1.1e-277) was a ZeroDivisionError inside the lift-off speed;
    it is the one line that names the fit."""
    with pytest.raises(ConfigError) as e:
        gym.make(ENV_ID, config={"design": {"lev_p0": 1.0834808428965808e-277}})
    assert "\n" not in str(e.value) and "lev_p0" in str(e.value)
