"""The known-vehicle LQG (``known_lqg``, ``known_preview_lqg``: issue 30, item 6) and the
privileged channel that tells it each vehicle's draw (capsule_gym.control.privileged)."""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import load_gains
from capsule_gym.control.factory import make_controller
from capsule_gym.control.lqg import KnownLQGController, lqg_design
from capsule_gym.control.privileged import tell_vehicles, vehicle_draws
from capsule_gym.control.registry import CONTROLLERS
from capsule_gym.envs.env import CapsuleEDSEnv
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
from capsule_gym.physics.params import load_model_config

SHORT = {"design": "A", "speed_kmh": 600.0, "irregularity": "paper", "duration_s": 1.0}


def _actions(name: str, seeds: list[int] | int, kw: dict) -> np.ndarray:
    """Every action of controller ``name`` in one episode: on a vector env of ``seeds`` (a
    list), or on the single env (one seed)."""
    ctl = make_controller(name, make_settings(**kw))
    env = (CapsuleEDSVectorEnv(num_envs=len(seeds), **kw) if isinstance(seeds, list)
           else CapsuleEDSEnv(**kw))
    obs, info = env.reset(seed=seeds)
    ctl.reset(len(seeds) if isinstance(seeds, list) else 1)
    if getattr(ctl, "privileged", False):
        tell_vehicles(ctl, vehicle_draws(info["variation"]))
    out = []
    for _ in range(env.batch.steps_per_episode):
        a = ctl.act(obs)
        out.append(a)
        obs, *_ = env.step(a)
    return np.array(out)


def test_on_the_nominal_vehicle_the_known_designs_are_the_nominal_ones() -> None:
    """On the nominal vehicle (no variation) ``known_lqg`` is ``lqg`` and
    ``known_preview_lqg`` is ``preview_lqg``: the same actions at every step of a short
    episode (vector env, and single env), to 1e-12, though the known design is made
    afresh from the vehicle's draw (it holds no nominal design of its own)."""
    kw = {**SHORT, "observation": "sensors"}
    lqg = _actions("lqg", [900_000, 900_001], kw)
    known = _actions("known_lqg", [900_000, 900_001], kw)
    assert np.abs(lqg).max() > 0.01  # the controller acts
    assert np.abs(known - lqg).max() <= 1e-12
    kw = {**SHORT, "observation": "sensors_preview"}
    prev = _actions("preview_lqg", 900_002, kw)
    known = _actions("known_preview_lqg", 900_002, kw)
    assert np.abs(prev).max() > 0.01
    assert np.abs(known - prev).max() <= 1e-12
    assert not KnownLQGController(make_settings(**{**SHORT, "observation": "sensors"}),
                                  load_gains("A").lqg).designs


def test_the_known_design_is_the_lqg_of_the_drawn_vehicle() -> None:
    """On a vehicle whose secondary stiffness is 20 % low and whose actuator has 8 Hz (10 Hz
    nominal), ``known_lqg``'s filter and gain are those of the LQG designed on settings
    built independently (the stiffness and the bandwidth set through the env's config) and
    differ from the nominal design's; what it is not told (delay, sensor noise and biases)
    leaves its design the nominal one's."""
    kw = {**SHORT, "duration_s": 0.1, "observation": "sensors",
          "variation": {"secondary_vertical_stiffness": -0.2,
                        "secondary_lateral_stiffness": -0.2, "actuator_bandwidth_hz": 8.0}}
    venv = CapsuleEDSVectorEnv(num_envs=1, **kw)
    obs, info = venv.reset(seed=3)
    nominal = make_settings(**{**SHORT, "observation": "sensors"})
    w = load_gains("A").lqg
    ctl = make_controller("known_lqg", nominal)
    ctl.reset(1)
    tell_vehicles(ctl, vehicle_draws(info["variation"]))
    ctl.act(obs)
    got = ctl.design_of(0)
    veh = load_model_config("A").vehicle
    soft = make_settings(**{**SHORT, "observation": "sensors"}, config={
        "vehicle": {"secondary_vertical_stiffness_N_m": 0.8 * veh.secondary_vertical_stiffness_N_m,
                    "secondary_lateral_stiffness_N_m": 0.8 * veh.secondary_lateral_stiffness_N_m},
        "env": {"actuator": {"bandwidth_hz": 8.0}}})
    want = lqg_design(soft, w, 600.0)
    nom = lqg_design(nominal, w, 600.0)
    scale = np.abs(want.K).max()
    assert got.K.shape == want.K.shape
    assert np.abs(got.K - want.K).max() <= 1e-8 * scale
    assert np.abs(got.kf.L - want.kf.L).max() <= 1e-8 * np.abs(want.kf.L).max()
    assert np.abs(nom.K - want.K).max() > 0.01 * scale  # the draw changes the design
    # told two vehicles that differ only in what it is not told: one design, the nominal's
    hidden = CapsuleEDSVectorEnv(num_envs=2, **{**kw, "variation": {
        "actuator_delay_s": 0.01, "gap_bias_m": [-5e-4, 5e-4], "accelerometer_noise": 1.0}})
    obs2, info2 = hidden.reset(seed=5)
    draws = vehicle_draws(info2["variation"])
    assert draws[0] != draws[1] and draws[0].actuator_delay_s == 0.01
    ctl.reset(2)
    tell_vehicles(ctl, draws)
    made = ctl.designs_made
    ctl.act(obs2)
    assert ctl.designs_made == made + 1 and ctl.design_of(0) is ctl.design_of(1)
    assert np.abs(ctl.design_of(0).K - nom.K).max() <= 1e-12 * np.abs(nom.K).max()


def test_a_controller_that_is_not_privileged_refuses_a_context() -> None:
    """Telling the vehicle to a controller that is not privileged is refused in one line
    (nothing is silently dropped); a privileged one that was not told its vehicle refuses to
    act, in one line; bad draws are refused in one line."""
    kw = {**SHORT, "duration_s": 0.1, "observation": "sensors"}
    venv = CapsuleEDSVectorEnv(num_envs=2, **kw)
    obs, info = venv.reset(seed=1)
    draws = vehicle_draws(info["variation"])
    lqg = make_controller("lqg", make_settings(**kw))
    with pytest.raises(ConfigError, match="controller lqg: is not privileged") as e:
        tell_vehicles(lqg, draws)
    assert "\n" not in str(e.value)
    known = make_controller("known_lqg", make_settings(**kw))
    known.reset(2)
    with pytest.raises(ConfigError, match="vehicle 0 was not told its draw") as e:
        known.act(obs)
    assert "\n" not in str(e.value)
    for bad in ([], draws[0], [info["variation"]]):
        with pytest.raises(ConfigError, match="draws: ") as e:
            tell_vehicles(known, bad)  # type: ignore[arg-type]
        assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="mask: expected 2") as e:
        tell_vehicles(known, draws, np.ones(3, dtype=bool))
    # the registry's flag and the class agree
    for spec in CONTROLLERS:
        if spec.make is not None:
            assert getattr(spec.make, "privileged", False) is spec.privileged, spec.name


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_after_an_autoreset_each_vehicle_runs_the_design_of_its_new_draw(mode: str) -> None:
    """A vector env with autoreset: at each episode start the channel gives each vehicle its
    new draw (read back from ``info["variation"]``, equal to the env's own), and each
    vehicle then runs the design that a fresh controller told only that draw makes; the
    draws, and so the designs, differ between vehicles and between episodes."""
    kw = {**SHORT, "duration_s": 0.1, "observation": "sensors",
          "variation": {"secondary_vertical_stiffness": [-0.25, 0.25]}}
    n = 2
    venv = CapsuleEDSVectorEnv(num_envs=n, autoreset_mode=mode, **kw)
    settings = make_settings(**{**kw, "variation": "none"})
    ctl = make_controller("known_lqg", settings)
    ref = make_controller("known_lqg", settings)
    obs, info = venv.reset(seed=11)
    ctl.reset(n)
    tell_vehicles(ctl, vehicle_draws(info["variation"]))
    starts = np.ones(n, dtype=bool)  # rows whose episode starts at this observation
    seen: list[tuple[object, np.ndarray]] = []
    pending = np.zeros(n, dtype=bool)
    for _ in range(2 * venv.batch.steps_per_episode + 2):
        a = ctl.act(obs)
        for i in map(int, np.nonzero(starts)[0]):
            draw = venv.batch.draws[i]
            assert vehicle_draws(info["variation"])[i] == draw
            ref.reset(1)
            tell_vehicles(ref, [draw])
            ref.act(obs[i])
            assert np.array_equal(ctl.design_of(i).K, ref.design_of(0).K)
            seen.append((draw, ctl.design_of(i).K))
        obs, _, te, tr, info = venv.step(a)
        done = te | tr
        starts = pending if mode == "next_step" else done
        if starts.any():
            ctl.reset(n, starts)
            tell_vehicles(ctl, vehicle_draws(info["variation"]), starts)
        pending = done if mode == "next_step" else np.zeros(n, dtype=bool)
    assert len(seen) >= 2 * n  # two episodes per vehicle at least
    assert len({d for d, _ in seen}) == len(seen)  # every episode a new vehicle
    ks = [k for _, k in seen]
    assert all(not np.array_equal(ks[0], k) for k in ks[1:])


def test_the_benchmark_tells_a_privileged_row_its_vehicles(tmp_path) -> None:
    """The benchmark's cells pass the vehicles to a privileged row (without them it could
    not act): on the nominal vehicle its rows are ``lqg``'s, and it is labelled privileged."""
    import csv

    from capsule_gym.studies.benchmark import run_benchmark
    from capsule_gym.studies.benchmark_spec import controller_label

    run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                  controllers=["lqg", "known_lqg"], duration_s=0.5, scenarios=["paper"],
                  jobs=1)
    with open(tmp_path / "benchmark.csv") as f:
        rows = list(csv.DictReader(f))
    by = {c: [(r["seed"], r["rms_vertical_mm_s2"], r["rms_lateral_mm_s2"]) for r in rows
              if r["controller"] == c] for c in ("lqg", "known_lqg")}
    assert len(by["lqg"]) == 2 and by["known_lqg"] == by["lqg"]
    assert controller_label("known_lqg") == "known_lqg (privileged)"
    assert "known_lqg (privileged)" in (tmp_path / "benchmark.md").read_text()
