"""Vehicle variation (issue 22): the draw's statistics and determinism, single env equal to
the vector env under variation, controllers never told the draw, bad specs refused in one
line, the nominal path unchanged, and the actuator delay exact."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import capsule_gym  # noqa: F401  (registers the env ids)
from capsule_gym import ENV_ID
from capsule_gym.config import ConfigError, config_dir, load_yaml
from capsule_gym.control.factory import make_controller
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.variation import (
    MODEL_PARAMETERS,
    PARAMETERS,
    VehicleDraw,
    apply_to_model,
    resolve_variation,
    variation_presets,
    variation_seeds,
)
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
from capsule_gym.physics import core
from capsule_gym.physics.fleet import Fleet, make_slot
from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.physics.params import load_model_config

SHORT = {"duration_s": 0.5}


def _yaml_vehicle() -> dict:
    return load_yaml(config_dir() / "vehicle.yaml")


# ------------------------------------------------------------------ presets and the draw
def test_presets_none_is_nominal_and_realistic_covers_every_parameter() -> None:
    presets = variation_presets()
    assert presets["none"] == {}
    assert resolve_variation("none").is_nominal and resolve_variation(None).is_nominal
    real = resolve_variation("realistic")
    assert not real.is_nominal
    assert {k for k, _, _ in real.ranges} == set(PARAMETERS)
    # the example ranges
    assert real.get("payload") == (0.0, 0.30)
    assert real.get("actuator_delay_s") == (0.0, 0.010)


def test_draw_statistics_match_the_spec() -> None:
    """2000 draws of `realistic`: every drawn SI value within nominal x (1 + [lo, hi])
    (relative) or [lo, hi] (absolute), and the mean of each within 4 standard errors of the
    uniform distribution's mean, from the YAML's nominal values (not the draw's code)."""
    cfg = load_model_config("A")
    spec = resolve_variation("realistic")
    rng = np.random.default_rng(12345)
    n = 2000
    nominal = VehicleDraw.nominal(cfg)
    draws = [spec.draw(rng, nominal) for _ in range(n)]
    veh = _yaml_vehicle()
    env = load_yaml(config_dir() / "env.yaml")

    def check(values: np.ndarray, nominal: float | None, key: str) -> None:
        lo, hi = spec.get(key)  # type: ignore[misc]
        rel = values / nominal - 1.0 if nominal is not None else values
        assert rel.min() >= lo - 1e-12 and rel.max() <= hi + 1e-12, key
        # the range is covered: extremes within 1 % of the width of its ends
        assert rel.min() < lo + 0.01 * (hi - lo) and rel.max() > hi - 0.01 * (hi - lo), key
        se = (hi - lo) / math.sqrt(12 * rel.size)
        assert abs(rel.mean() - 0.5 * (lo + hi)) < 4 * se, key

    for attr, yaml_key in (("carbody_mass_kg", "carbody_mass_kg"),
                           ("carbody_pitch_inertia_kg_m2", "carbody_pitch_inertia_kg_m2")):
        check(np.array([getattr(d, attr) for d in draws]), veh[yaml_key], "payload")
    for attr, key, yaml_key in (
            ("secondary_vertical_stiffness_N_m", "secondary_vertical_stiffness",
             "secondary_vertical_stiffness_N_m"),
            ("secondary_lateral_damping_N_s_m", "secondary_lateral_damping",
             "secondary_lateral_damping_N_s_m")):
        pairs = np.array([getattr(d, attr) for d in draws])
        for b in range(2):  # each bogie its own draw
            check(pairs[:, b], veh[yaml_key], key)
        assert abs(np.corrcoef(pairs[:, 0], pairs[:, 1])[0, 1]) < 0.1  # drawn apart
    check(np.array([d.primary_damping_ratio_vertical for d in draws]),
          veh["primary_damping_ratio_vertical"], "primary_damping_vertical")
    check(np.array([d.actuator_bandwidth_hz for d in draws]), None, "actuator_bandwidth_hz")
    check(np.array([d.actuator_delay_s for d in draws]), None, "actuator_delay_s")
    check(np.array([d.gap_noise_m for d in draws]), env["sensors"]["gap_noise_m"],
          "gap_noise")
    bias = np.array([d.accelerometer_bias_m_s2 for d in draws])
    assert bias.shape == (n, 6)
    for ch in range(6):
        check(bias[:, ch], None, "accelerometer_bias_m_s2")
    # payload scales mass and inertias by the same factor
    d = draws[0]
    assert math.isclose(d.carbody_mass_kg / veh["carbody_mass_kg"],
                        d.carbody_yaw_inertia_kg_m2 / veh["carbody_yaw_inertia_kg_m2"])


def test_fixed_values_draw_nothing_and_apply_to_model() -> None:
    cfg = load_model_config("A")
    spec = resolve_variation({"payload": 0.3, "secondary_vertical_stiffness": -0.1})
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    d = spec.draw(rng, cfg)
    assert rng.bit_generator.state == state  # fixed values consume no random numbers
    veh = _yaml_vehicle()
    assert math.isclose(d.carbody_mass_kg, 1.3 * veh["carbody_mass_kg"])
    assert np.allclose(d.secondary_vertical_stiffness_N_m,
                       0.9 * veh["secondary_vertical_stiffness_N_m"])
    m = apply_to_model(cfg, d)
    assert math.isclose(m.vehicle.carbody_mass_kg, 1.3 * veh["carbody_mass_kg"])
    # the core's row carries the drawn secondary: each unit of a side half of a bogie's k_sv
    from capsule_gym.physics.model import param_row

    p = param_row(m, 600.0)
    k = 0.5 * 0.9 * veh["secondary_vertical_stiffness_N_m"]
    assert math.isclose(p[core.P_KSV], k) and math.isclose(p[core.P_KSV_R], k)
    assert p[core.P_LOAD] > param_row(cfg, 600.0)[core.P_LOAD]  # the heavier carbody


def test_corners_are_every_combination_of_the_model_ranges() -> None:
    cfg = load_model_config("A")
    spec = resolve_variation("model")
    corners = spec.corners(cfg)
    k = len([p for p in MODEL_PARAMETERS if spec.get(p) and spec.get(p)[0] < spec.get(p)[1]])
    assert len(corners) == 2 ** k == 128
    masses = {round(c.carbody_mass_kg, 6) for c in corners}
    m0 = _yaml_vehicle()["carbody_mass_kg"]
    assert masses == {round(m0, 6), round(1.3 * m0, 6)}
    keys = {(c.carbody_mass_kg, c.secondary_vertical_stiffness_N_m,
             c.secondary_lateral_stiffness_N_m, c.secondary_vertical_damping_N_s_m,
             c.secondary_lateral_damping_N_s_m, c.primary_damping_ratio_vertical,
             c.primary_damping_ratio_lateral) for c in corners}
    assert len(keys) == 128  # all distinct
    # actuator and sensors stay nominal at the corners
    nominal = VehicleDraw.nominal(cfg)
    assert all(c.actuator_bandwidth_hz == nominal.actuator_bandwidth_hz
               and c.actuator_delay_s == 0.0 for c in corners)


# ------------------------------------------------------------------ the env
def _episode(env: gym.Env, seed: int, actions: np.ndarray) -> tuple[list, list, dict]:
    obs, info = env.reset(seed=seed)
    out, rew = [obs], []
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append(obs)
        rew.append(r)
        if te or tr:
            break
    return out, rew, info["variation"]


def test_same_seed_same_draw_and_reported_at_reset_and_step() -> None:
    env = gym.make(ENV_ID, variation="realistic", **SHORT)
    _, info1 = env.reset(seed=7)
    _, _, _, _, step_info = env.step(np.zeros(6))
    _, info2 = env.reset(seed=7)
    _, info3 = env.reset(seed=8)
    assert info1["variation"] == info2["variation"] == step_info["variation"]
    assert info3["variation"] != info1["variation"]
    json.dumps(info1["variation"])  # JSON-able
    # the guideway of a seed does not depend on the variation (drawn before the vehicle)
    nominal = gym.make(ENV_ID, control="passive", **SHORT)
    varied = gym.make(ENV_ID, control="passive", variation="model", **SHORT)
    nominal.reset(seed=7)
    varied.reset(seed=7)
    assert np.array_equal(nominal.unwrapped.batch.fleet.prof,  # type: ignore[attr-defined]
                          varied.unwrapped.batch.fleet.prof)  # type: ignore[attr-defined]


def test_draw_is_the_same_in_a_fresh_process() -> None:
    code = ("import json, gymnasium as gym, capsule_gym; "
            f"e = gym.make({ENV_ID!r}, variation='realistic', duration_s=0.5); "
            "print(json.dumps(e.reset(seed=11)[1]['variation']))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    here = gym.make(ENV_ID, variation="realistic", **SHORT).reset(seed=11)[1]
    assert json.loads(out.stdout) == json.loads(json.dumps(here["variation"]))


@pytest.mark.parametrize(("observation", "threads"),
                         [("sensors", 1), ("full_preview", 1), ("sensors", 2)])
def test_single_env_equals_the_vector_env_under_variation(
        observation: str, threads: int, on_core_threads: Any) -> None:
    """Each sub-env of the batch its own draw, bit-identical to the single env of its seed
    (observations with the drawn noise and biases, rewards, the reported draw); threads 2:
    every vector step on the core's helper threads (threshold 0), the single envs alone."""
    on_core_threads(threads)
    _vector_equals_single(observation)


def _vector_equals_single(observation: str) -> None:
    acts = np.random.default_rng(1).uniform(-1, 1, (50, 6))
    kw = {"variation": "realistic", "observation": observation, **SHORT}
    seeds = [21, 22, 23]
    venv = CapsuleEDSVectorEnv(3, **kw)
    vo, vinfo = venv.reset(seed=seeds)
    vobs, vrew = [vo], []
    for a in acts:
        o, r, _, _, _ = venv.step(np.stack([a, a, a]))
        vobs.append(o)
        vrew.append(r)
    masses = set()
    for i, s in enumerate(seeds):
        obs, rew, var = _episode(gym.make(ENV_ID, **kw), s, acts)
        assert all(np.array_equal(a, b[i]) for a, b in zip(obs, vobs, strict=False))
        assert np.array_equal(rew, [r[i] for r in vrew][:len(rew)])
        for key, val in var.items():
            assert np.array_equal(np.asarray(val), vinfo["variation"][key][i]), key
        masses.add(var["carbody_mass_kg"])
    assert len(masses) == 3  # each sub-env its own draw


def test_a_spec_of_nominal_values_is_the_nominal_vehicle() -> None:
    """The variation path (draw, apply_to_model, the row, the per-vehicle sensor errors)
    with every value at its nominal reproduces the default env bit for bit."""
    veh = _yaml_vehicle()
    env = load_yaml(config_dir() / "env.yaml")
    spec = {k: 0.0 for k in PARAMETERS}
    spec["actuator_bandwidth_hz"] = env["actuator"]["bandwidth_hz"]
    acts = np.random.default_rng(2).uniform(-1, 1, (50, 6))
    for observation in ("full", "sensors_preview"):
        a = _episode(gym.make(ENV_ID, observation=observation, **SHORT), 3, acts)
        b = _episode(gym.make(ENV_ID, observation=observation, variation=spec,
                              **SHORT), 3, acts)
        assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0], strict=True))
        assert a[1] == b[1]
        assert a[2] == b[2]  # the default env reports its nominal vehicle
    assert a[2]["carbody_mass_kg"] == veh["carbody_mass_kg"]
    assert a[2]["secondary_vertical_stiffness_N_m"] == (
        veh["secondary_vertical_stiffness_N_m"],) * 2


@pytest.mark.parametrize("name", ["passive", "skyhook", "lqr", "preview_lqr"])
def test_classical_controllers_are_never_told_the_draw(name: str) -> None:
    """A controller made on settings with any variation acts exactly as the one made on
    the nominal settings: its gains come from the nominal model only."""
    obs_mode = {"skyhook": "sensors", "preview_lqr": "full_preview"}.get(name, "full")
    control = "passive" if name == "passive" else "active"
    wild = {"payload": 0.5, "secondary_vertical_stiffness": -0.5,
            "secondary_lateral_damping": [-0.5, 0.5], "actuator_bandwidth_hz": 4.0}
    ctls = [make_controller(name, make_settings(observation=obs_mode, control=control,
                                                variation=v))
            for v in ("none", "realistic", wild)]
    venv = CapsuleEDSVectorEnv(2, observation=obs_mode, control=control,
                               variation="realistic", **SHORT)
    obs, _ = venv.reset(seed=[5, 6])
    for c in ctls:
        c.reset(2)
    for _ in range(20):
        acts = [c.act(obs) for c in ctls]
        assert all(np.array_equal(acts[0], a) for a in acts[1:])
        obs, *_ = venv.step(acts[0])
    for c in ctls[1:]:  # and the gain arrays themselves
        for key, val in vars(ctls[0]).items():
            if isinstance(val, np.ndarray) and val.dtype.kind == "f" and val.ndim == 2:
                assert np.array_equal(val, vars(c)[key]), (name, key)


@pytest.mark.parametrize(("value", "match"), [
    ("rough", r"^variation: 'rough' is not a variation preset; allowed values: none, "),
    ({"paylod": 0.1}, r"^variation\.paylod: unknown parameter; allowed: payload, "),
    ({"payload": [0.3, 0.1]}, r"^variation\.payload: lo > hi .* allowed: "),
    ({"payload": [0.0, 5.0]}, r"^variation\.payload: .* outside the physical bounds; allowed"),
    ({"payload": "heavy"}, r"^variation\.payload: got 'heavy'; allowed: a number or a range"),
    ({"payload": [0.0, float("nan")]}, r"^variation\.payload: .* not finite"),
    ({"actuator_delay_s": [0.0, 0.02]}, r"^variation\.actuator_delay_s: .* exceeds the "
                                        r"control interval"),
    ({"actuator_bandwidth_hz": [4.0, 900.0]}, r"^variation\.actuator_bandwidth_hz: .* not "
                                              r"resolved by the RK4 step"),
    ({"secondary_vertical_stiffness": [-1.5, 0.0]}, r"^variation\.secondary_vertical_stiff"),
    (42, r"^variation: expected a preset name"),
])
def test_bad_variation_specs_are_refused_in_one_line(value: object, match: str) -> None:
    for make in (lambda: gym.make(ENV_ID, variation=value),
                 lambda: CapsuleEDSVectorEnv(2, variation=value)):
        with pytest.raises(ConfigError, match=match) as exc:
            make()
        assert "\n" not in str(exc.value)


def test_heavy_payload_below_lift_off_is_refused() -> None:
    from capsule_gym.physics.model import liftoff_speed_kmh

    cfg = load_model_config("A")
    heavy = apply_to_model(cfg, resolve_variation({"payload": 0.5}).corners(cfg)[0])
    v = 0.5 * (liftoff_speed_kmh(cfg) + liftoff_speed_kmh(heavy))  # nominal lifts off, heavy not
    make_settings(speed_kmh=v)
    with pytest.raises(ConfigError, match=r"^variation\.payload: up to 0.5 .* does not "
                                          r"levitate"):
        make_settings(speed_kmh=v, variation={"payload": [0.0, 0.5]})


def test_seed_ranges_are_disjoint_from_each_other_and_the_benchmark() -> None:
    from capsule_gym.config import ConfigError
    from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0

    valid, tuning = set(variation_seeds("validation")), set(variation_seeds("tuning"))
    assert len(valid) == 20 and not valid & tuning
    assert not (valid | tuning) & set(range(HELD_OUT_SEED0, HELD_OUT_SEED0 + 100))
    assert variation_seeds("robust_benchmark") == sorted(valid)  # the name before issue 30
    with pytest.raises(ConfigError, match="seeds: 'test' is not known; allowed values: "
                                          "tuning, validation"):
        variation_seeds("test")  # the sealed draws are the benchmark's alone


# ------------------------------------------------------------------ the actuator delay
def _lag_fleet(tau: float, delay: float, interval: float) -> Fleet:
    cfg = load_model_config("A")
    slot = make_slot(cfg, 600.0, interval, 0.2, resolve_irregularity("none"),
                     np.random.default_rng(0), coil_ripple=False,
                     vehicle=lambda r: (cfg, tau, delay))
    return Fleet.from_slots([slot])


@pytest.mark.parametrize("delay", [0.0, 0.0013, 0.0037, 0.005, 0.0099, 0.010])
def test_delay_is_exact_against_the_shifted_first_order_lag(delay: float) -> None:
    """A step command at t = 0 through the lag tau with a pure delay d: the applied force
    is u (1 - exp(-(t - d) / tau)) for t >= d and 0 before, at 0.5 ms resolution. The
    delay is not on the RK4 grid (its step splits at the switch): a delay rounded to the
    step would miss by up to ~u dt / tau."""
    tau = 1.0 / (2 * math.pi * 10.0)
    interval = 0.0005
    f = _lag_fleet(tau, delay, interval)
    u = np.array([100.0, -50.0, 30.0, 0.0, 80.0, -20.0])
    f.u[0] = u
    rec, _ = f.run(40)  # 20 ms in one call: the delay from the call's start
    t = interval * np.arange(1, 41)
    want = np.where(t >= delay, 1.0 - np.exp(-np.maximum(t - delay, 0.0) / tau), 0.0)
    got = rec[0, :, 2 * core.NQ:]
    assert np.allclose(got, want[:, None] * u[None, :], rtol=0, atol=1e-6 * 100.0)
    assert f.params[0, core.P_UPREV:core.P_UPREV + core.NU].tolist() == u.tolist()


def test_delay_in_the_env_holds_the_previous_command() -> None:
    """Through the env: command u1 then u2 over two control intervals T with delay d; the
    applied force after each step follows the piecewise lag (independently written)."""
    bandwidth = 10.0
    tau = 1.0 / (2 * math.pi * bandwidth)
    T = 0.01
    for d in (0.0, 0.0042, 0.01):
        env = gym.make(ENV_ID, variation={"actuator_delay_s": d}, **SHORT)
        env.reset(seed=0)
        fmax = np.asarray(env.unwrapped.batch.force_max)  # type: ignore[attr-defined]
        a1 = np.array([0.5, -0.5, 0.2, 0.1, -0.3, 0.4])
        a2 = -a1
        f1 = env.step(a1)[4]["actuator_force_N"]
        f2 = env.step(a2)[4]["actuator_force_N"]
        u1, u2 = a1 * fmax, a2 * fmax
        # after step 1: 0 until d, then towards u1 for T - d
        want1 = u1 * (1 - math.exp(-(T - d) / tau))
        # step 2: towards u1 until T + d, then towards u2 until 2T
        f_sw = u1 * (1 - math.exp(-T / tau))
        want2 = u2 + (f_sw - u2) * math.exp(-(T - d) / tau)
        assert np.allclose(f1, want1, atol=1e-6 * fmax.max()), d
        assert np.allclose(f2, want2, atol=1e-6 * fmax.max()), d


def test_autoreset_draws_a_new_vehicle_and_final_info_keeps_the_old() -> None:
    """SAME_STEP autoreset: the step that ends an episode reports the new episode's vehicle
    in info["variation"] and the ended one's in final_info; NEXT_STEP reports the new one
    with the reset observation."""
    venv = CapsuleEDSVectorEnv(2, variation="realistic", duration_s=0.03,
                               autoreset_mode="same_step")
    _, info = venv.reset(seed=[1, 2])
    old = info["variation"]["carbody_mass_kg"].copy()
    for _ in range(3):
        _, _, _, tr, info = venv.step(np.zeros((2, 6)))
    assert tr.all()
    assert np.array_equal(info["final_info"]["variation"]["carbody_mass_kg"], old)
    new = info["variation"]["carbody_mass_kg"]
    assert np.all(new != old)
    assert np.array_equal(new, [d.carbody_mass_kg for d in venv.batch.draws])
    nxt = CapsuleEDSVectorEnv(2, variation="realistic", duration_s=0.03)
    nxt.reset(seed=[1, 2])
    for _ in range(4):
        _, _, _, _, info2 = nxt.step(np.zeros((2, 6)))
    # the same streams: the second episode's vehicles are the same in both modes
    assert np.array_equal(info2["variation"]["carbody_mass_kg"], new)


def test_every_draw_field_is_set_by_exactly_one_parameter() -> None:
    """The spec's parameters name the draw fields they set (one table): every field of
    VehicleDraw but none twice, and a relative one scales its fields by 1 + value."""
    import dataclasses

    from capsule_gym.envs.variation import PARAMETERS

    named = [f for p in PARAMETERS.values() for f in p.fields]
    assert sorted(named) == sorted(f.name for f in dataclasses.fields(VehicleDraw))
    cfg = load_model_config("A")
    nominal = VehicleDraw.nominal(cfg)
    d = resolve_variation({"primary_damping_lateral": 0.5}).draw(np.random.default_rng(0), nominal)
    assert math.isclose(d.primary_damping_ratio_lateral,
                        1.5 * _yaml_vehicle()["primary_damping_ratio_lateral"])
