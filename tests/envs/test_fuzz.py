"""Property-based fuzz of the env's arguments and configs (issue 11), of vehicle variation
specs, policy files and the command line (issue 32).

Each random argument set either builds a working env whose episode runs to its end with
finite observations, rewards and comfort metrics, or raises a clean error: a ConfigError /
ValueError of one line that starts with the name of an argument or config field, raised
from capsule-gym's own code (not from inside numpy, numba, scipy or Gymnasium). A value
drawn from a list of known-invalid values must never be accepted. A tampered policy file
is run or refused with one line starting ``policy:``; a command line ends with status 0 or
with status 2 and one line on stderr, never a traceback.

Every test runs twice: on its fixed examples (``derandomize=True``, the same every run)
and on fresh ones drawn from a seed that changes every run (printed; ``pytest -s`` shows
it, and a failure names it). ``CAPSULE_GYM_FUZZ_SEED=<seed>`` replays those (see
tests/README.md). Run with ``pytest -s`` to see the counts.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import random
import shutil
import struct
import tempfile
import traceback
import zipfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import capsule_gym  # noqa: F401
from capsule_gym import ENV_ID
from capsule_gym.config import ConfigError, resource_dir

hypothesis = pytest.importorskip("hypothesis")
st = pytest.importorskip("hypothesis.strategies")

NAN, INF = float("nan"), float("inf")
HUGE = 10 ** 400  # an exact int (YAML, JSON, Python) that no float holds
N_EXAMPLES = 400
#: fresh examples per run (beside the fixed ones)
N_FRESH = 100
#: the seed of this run's fresh examples: CAPSULE_GYM_FUZZ_SEED replays a run
SEED = int(os.environ.get("CAPSULE_GYM_FUZZ_SEED") or random.SystemRandom().randrange(2 ** 32))
REPLAY = f"replay with CAPSULE_GYM_FUZZ_SEED={SEED}"
ARG_ROOTS = ("design", "speed_kmh", "control", "irregularity", "duration_s", "control_hz",
             "coil_ripple", "observation", "config", "vehicle", "simulation", "env",
             "render_mode", "action", "variation")


def fixed_and_fresh(body: Callable[..., None], n_fixed: int, n_fresh: int,
                    **strategies: Any) -> None:
    """Run the hypothesis test ``body`` on ``n_fixed`` fixed examples (derandomized) and
    ``n_fresh`` fresh ones from :data:`SEED`; no example database (the seed replays)."""
    common: dict[str, Any] = {"deadline": None, "database": None,
                              "suppress_health_check": list(hypothesis.HealthCheck)}
    test = hypothesis.given(**strategies)(body)
    hypothesis.settings(max_examples=n_fixed, derandomize=True, **common)(test)()
    print(f"\nfuzz {body.__name__}: fresh examples from seed {SEED} ({REPLAY})")
    fresh = hypothesis.settings(max_examples=n_fresh, derandomize=False, **common)(
        hypothesis.given(**strategies)(body))
    hypothesis.seed(SEED)(fresh)()


def tally(what: str, counts: Counter[str], failures: list[str],
          at_least: dict[str, int]) -> None:
    """Print a fuzz run's counts and its first failures; fail unless every outcome of
    ``at_least`` came up that often (both sides exercised) and nothing failed."""
    print(f"\nfuzz {what}: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
    for f in failures[:20]:
        print("  FAIL", f)
    for outcome, n in at_least.items():
        assert counts[outcome] >= n, (outcome, counts[outcome], n)
    assert not failures, (REPLAY, failures[:5])


def tagged(good: list[Any], bad: list[Any]) -> Any:
    """Values with a validity tag: (value, True) fits the argument, (value, False) not."""
    return st.one_of(st.sampled_from([(v, True) for v in good]),
                     st.sampled_from([(v, False) for v in bad]))


ARGS = {
    "design": tagged(["A", "B", "C"], ["D", "", 1, None, ["A"]]),
    "speed_kmh": tagged([300.0, 600, 999.0, np.int64(700), np.float32(450.0), [300.0, 900.0],
                         (400, 500), np.array([350.0, 800.0])],
                        [0.0, -5.0, 100.0, 1200.0, NAN, INF, "fast", [300.0, "abc"],
                         [900.0, 300.0], [300.0], True, None, HUGE, -HUGE, [300.0, HUGE],
                         10 ** 5000]),
    "control": tagged(["passive", "active"], ["semi", 0, None]),
    "irregularity": tagged(["paper", "none", "fra6", "german-low", None,
                            {"preset": "fra5", "vertical_scale": 0.5}],
                           ["bumpy", 5, {"preset": "fra6", "vertical_scale": NAN},
                            {"preset": "fra6", "wavelength_min_m": -1.0},
                            {"preset": "fra6", "wavelength_max_m": 1e12}]),
    "duration_s": tagged([0.02, 0.03, 0.05, np.float32(0.04), np.float64(0.03)],
                         [0.0, -1.0, 0.015, NAN, INF, 1e9, "1", None, HUGE]),
    "control_hz": tagged([100.0, 200, 50.0, np.int64(100)],
                         [0.0, -10.0, NAN, INF, 33.33, "100", HUGE]),
    "coil_ripple": tagged([True, False, np.bool_(False)], ["yes", 1, None]),
    "observation": tagged(["full", "sensors"], ["partial", 1]),
    "variation": tagged(["none", None, "model", {"payload": [0.0, 0.3]},
                         {"secondary_vertical_damping": 0.5, "gap_bias_m": [-0.001, 0.001]}],
                        ["heavy", 5, [0.1], {"mass": 0.1}, {"payload": HUGE},
                         {"payload": [0.3, 0.0]}, {"payload": NAN}, {"payload": [0.0, INF]},
                         {"gap_bias_m": [0.0, 1.0]}, {"actuator_delay_s": [0.0, 0.5]},
                         {"payload": "x"}, {"payload": [0.0, 0.1, 0.2]}]),
}

PARAMETER_NAMES = ("payload", "secondary_vertical_stiffness", "secondary_lateral_damping",
                   "primary_damping_vertical", "actuator_bandwidth_hz", "actuator_delay_s",
                   "accelerometer_noise", "accelerometer_bias_m_s2", "gap_bias_m",
                   "stroke_noise", "bogus")

number = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                   st.floats(min_value=-1e3, max_value=1e5), st.integers(-10, 10**7),
                   st.sampled_from([NAN, INF, -INF, 0.0, -1.0, "x", None, [1.0], True, HUGE,
                                    -HUGE, 2 ** 64, 10 ** 5000]))
CONFIG_FIELDS = {
    "design": ["lev_p0", "lev_p2", "guid_q0", "d_lev", "pole_pitch_m", "lev_osc_p0"],
    "vehicle": ["carbody_mass_kg", "bogie_mass_kg", "secondary_vertical_stiffness_N_m",
                "secondary_lateral_damping_N_s_m", "magnet_height_m", "bogie_spacing_m",
                "primary_damping_ratio_vertical"],
    "simulation": ["max_step_s", "points_per_ripple_period", "profile_dx_m", "output_hz",
                   "irregularity_fade_in_m", "speed_kmh_max"],
}
ENV_FIELDS = {"actuator": ["bandwidth_hz", "vertical_force_max_kN"],
              "reward": ["comfort_knee_m_s2", "force_weight"],
              "limits": ["stroke_vertical_m", "magnet_vertical_m"],
              "observation": ["clip", "gap_scale_m"],
              "sensors": ["gap_noise_m"]}


@st.composite
def configs(draw: Any) -> Any:
    """A config override: usually a few numeric fields, sometimes a malformed section."""
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return draw(st.sampled_from([5, [], "nope.yaml", {"vehicle": 5}, {"vehicle": []},
                                     {"carbody": {}}, {"env": [1]},
                                     {"vehicle": {"magnet_x_m": [0.0, NAN, 1.0, 2.0]}},
                                     {"vehicle": {"magnet_x_m": "abc"}}])), False
    cfg: dict[str, Any] = {}
    for _ in range(draw(st.integers(1, 3))):
        section = draw(st.sampled_from([*CONFIG_FIELDS, "env"]))
        if section == "env":
            sub = draw(st.sampled_from(list(ENV_FIELDS)))
            field = draw(st.sampled_from(ENV_FIELDS[sub]))
            cfg.setdefault("env", {}).setdefault(sub, {})[field] = draw(number)
        else:
            field = draw(st.sampled_from(CONFIG_FIELDS[section]))
            cfg.setdefault(section, {})[field] = draw(number)
    return cfg, None  # validity not known in advance: judged by the outcome checks


@st.composite
def variations(draw: Any) -> Any:
    """A variation spec: a few parameters, each a number or a [lo, hi] range drawn from
    inside and outside its bounds (and beyond float range); validity judged by the
    outcome."""
    spec: dict[str, Any] = {}
    for name in draw(st.lists(st.sampled_from(PARAMETER_NAMES), min_size=1, max_size=3,
                              unique=True)):
        lo = draw(st.one_of(st.floats(-1.0, 1.0), number))
        spec[name] = draw(st.sampled_from([lo, [lo, lo], [lo, draw(number)],
                                           [0.0, abs(lo) if is_small(lo) else 0.1]]))
    return spec, None


def is_small(x: Any) -> bool:
    return isinstance(x, float) and math.isfinite(x) and abs(x) < 1.0


def _is_clean(exc: BaseException) -> str | None:
    """None if ``exc`` is a clean error, else why not."""
    if not isinstance(exc, ConfigError | ValueError):
        return f"{type(exc).__name__} is not a ConfigError/ValueError"
    msg = str(exc)
    if "\n" in msg or not msg:
        return "not one line"
    head = msg.split(":", 1)[0]
    root = head.split(".")[0].split("[")[0].split(" ")[0]
    if root not in ARG_ROOTS:
        return f"does not start with an argument name: {msg[:80]!r}"
    frames = traceback.extract_tb(exc.__traceback__)
    inner = frames[-1].filename if frames else ""
    if "capsule_gym" not in inner:
        return f"raised inside {inner}"
    return None


def _finite(x: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(x, dtype=np.float64))))


def _episode_metrics(acc: list[np.ndarray], hz: float) -> list[float]:
    """The benchmark's comfort metrics of an episode's carbody accelerations (vertical,
    lateral): RMS, ISO 2631-1 weighted RMS, Sperling Wz (as control/evaluate.py computes
    them)."""
    from capsule_gym import comfort, ride_indices

    a = np.asarray(acc, dtype=np.float64)
    return [float(np.sqrt(np.mean(a[:, 0] ** 2))), float(np.sqrt(np.mean(a[:, 1] ** 2))),
            float(comfort.weighted_rms(a[:, 0], hz, "Wk")),
            float(comfort.weighted_rms(a[:, 1], hz, "Wd")),
            float(ride_indices.sperling_wz(a[:, 0], hz, "vertical")),
            float(ride_indices.sperling_wz(a[:, 1], hz, "lateral"))]


def test_fuzz_env_arguments_and_configs() -> None:
    from capsule_gym.config import show

    counts: Counter[str] = Counter()
    failures: list[str] = []

    def env_arguments(args: dict[str, Any], config: Any, variation: Any,
                      actions: list[float]) -> None:
        counts["tried"] += 1
        kwargs = {k: v for k, (v, _) in args.items()}
        invalid = [k for k, (_, ok) in args.items() if not ok]
        kwargs.setdefault("duration_s", 0.05)  # keep episodes short, metrics computable
        kwargs.setdefault("coil_ripple", False)
        if config is not None:
            kwargs["config"] = config[0]
            if config[1] is False:
                invalid.append("config")
        if variation is not None and "variation" not in kwargs:
            kwargs["variation"] = variation[0]
        label = show(kwargs, 300)
        try:
            env = gym.make(ENV_ID, **kwargs)
            obs, _ = env.reset(seed=0)
            ok = _finite(obs)
            a = np.asarray(actions, dtype=np.float32)[: env.action_space.shape[0]]
            acc = []
            done = False
            while not done:  # the whole episode: its metrics are computed at the end
                obs, r, te, tr, info = env.step(a)
                acc.append(info["carbody_acc_m_s2"])
                ok = ok and _finite(obs) and math.isfinite(r)
                done = te or tr
            hz = env.unwrapped.settings.control_hz
            env.close()
            if len(acc) >= 2:  # one-step episodes: issue 32 item 4 (their own tests)
                ok = ok and _finite(_episode_metrics(acc, hz))
                counts["metrics"] += 1
        except Exception as exc:  # noqa: BLE001 - every outcome is classified
            why = _is_clean(exc)
            if why is None:
                counts["clean error"] += 1
            else:
                counts["failure"] += 1
                failures.append(f"{why}: {type(exc).__name__}: {str(exc)[:200]} <- {label}")
            return
        if not ok:
            counts["failure"] += 1
            failures.append(f"non-finite observation, reward or metric <- {label}")
        elif invalid:
            counts["failure"] += 1
            failures.append(f"accepted invalid {invalid} <- {label}")
        else:
            counts["accepted"] += 1

    fixed_and_fresh(env_arguments, N_EXAMPLES, N_FRESH,
                    args=st.fixed_dictionaries({}, optional=ARGS),
                    config=st.one_of(st.none(), configs()),
                    variation=st.one_of(st.none(), st.none(), variations()),
                    actions=st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6))
    tally("env arguments", counts, failures,
          {"tried": 300, "accepted": 30, "clean error": 30, "metrics": 30})


# ------------------------------------------------------------------ policy files (issue 32)
#: JSON values a tampered field may hold: every JSON type, numbers past float and int64,
#: NaN and inf (Python's json writes and reads them)
json_value = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 10 ** 6), st.floats(width=64),
    st.sampled_from([HUGE, -HUGE, 2 ** 63, 1e300, -1e300, 0, -1, 41, 43, 5, 7, "", "A", "B",
                     "full", "sensors", "td3", "sac", "linear", "Tanh", "float64"]),
    st.text(max_size=4), st.lists(st.integers(-2, 2) | st.floats(-2, 2), max_size=4),
    st.dictionaries(st.sampled_from(["a", "design", "env", "mean"]), st.integers(0, 3),
                    max_size=2))


def _paths(obj: Any, prefix: tuple[Any, ...] = (), depth: int = 3) -> list[tuple[Any, ...]]:
    """Every key path of a JSON document down to ``depth`` (lists: their first two items)."""
    out = [prefix] if prefix else []
    if depth == 0:
        return out
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k), depth - 1)
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:2]):
            out += _paths(v, (*prefix, i), depth - 1)
    return out


SHIPPED_A = resource_dir("capsule_gym._policies") / "A"
#: the fuzzed policy: policies/A as a plain policy (its residual's LQR base, which costs a
#: Riccati solution per speed to build, left out: the files' checks are the subject here)
DOCS = {f: json.loads((SHIPPED_A / f).read_text()) for f in ("meta.json", "policy.json")}
del DOCS["meta.json"]["residual"]
PATHS = {f: _paths(d) for f, d in DOCS.items()}


@st.composite
def tampered_json(draw: Any) -> Any:
    """(file, new text, what changed): one field of meta.json or policy.json replaced or
    deleted."""
    import copy

    file = draw(st.sampled_from(sorted(DOCS)))
    doc = copy.deepcopy(DOCS[file])
    path = draw(st.sampled_from(PATHS[file]))
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if draw(st.integers(0, 5)) == 0 and isinstance(parent, dict):
        del parent[path[-1]]
        what = "deleted"
    else:
        parent[path[-1]] = value = draw(json_value)
        what = f"= {'an integer of 400 digits' if value in (HUGE, -HUGE) else repr(value)}"
    return file, json.dumps(doc), f"{'.'.join(map(str, path))} {what}"


@st.composite
def tampered_weights(draw: Any) -> Any:
    """safetensors bytes: a header length, header bytes or header JSON changed."""
    raw = (SHIPPED_A / "policy.safetensors").read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    kind = draw(st.integers(0, 3))
    if kind == 0:  # the header length
        return struct.pack("<Q", draw(st.integers(0, 2 ** 64 - 1) | st.integers(0, n + 8))) \
            + raw[8:]
    if kind == 1:  # a byte of the header
        i = draw(st.integers(8, 8 + n - 1))
        return raw[:i] + bytes([draw(st.integers(0, 255))]) + raw[i + 1:]
    name = draw(st.sampled_from(sorted(k for k in header if k != "__metadata__")))
    field = draw(st.sampled_from(["dtype", "shape", "data_offsets"]))
    header[name][field] = draw(st.sampled_from(["F16", "I64", "BOOL", "XX", [64], [64, 64, 2],
                                                [10 ** 12], [0, 10 ** 12], [-1, 3], []])
                               | json_value)
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + raw[8 + n:]


@st.composite
def sb3_zips(draw: Any) -> Any:
    """Bytes of a model.zip: an SB3-like ``data`` entry (valid, random JSON, oversized), no
    ``data``, or no zip at all."""
    kind = draw(st.integers(0, 4))
    if kind == 0:
        return draw(st.binary(max_size=64))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        if kind == 1:
            zf.writestr("policy.pth", b"x")
        elif kind == 2:  # just above the metadata cap: refused from the directory
            zf.writestr("data", b" " * (4 * 2 ** 20 + 1))
        else:
            module = draw(st.sampled_from(["stable_baselines3.td3.policies",
                                           "stable_baselines3.common.policies", "os", ""]))
            data = {"policy_class": {"__module__": module}} if kind == 3 else draw(json_value)
            zf.writestr("data", json.dumps(data))
    return buf.getvalue()


def _is_clean_policy_error(exc: BaseException) -> str | None:
    if not isinstance(exc, ConfigError):
        return f"{type(exc).__name__} is not a ConfigError"
    msg = str(exc)
    if "\n" in msg or not msg.startswith(("policy:", "residual")) or len(msg) > 600:
        return f"not one short line starting with 'policy:': {msg[:120]!r}"
    frames = traceback.extract_tb(exc.__traceback__)
    if frames and "capsule_gym" not in frames[-1].filename:
        return f"raised inside {frames[-1].filename}"
    return None


def test_fuzz_policy_files() -> None:
    """A shipped policy with one file tampered: it runs (finite actions) or is refused with
    one line starting ``policy:``; a bare model.zip is always refused (pickles need
    --allow-pickle) in one line, whatever it holds."""
    from capsule_gym.config import show
    from capsule_gym.control.policy import PolicyController
    from capsule_gym.control.policy_env import policy_env_kwargs
    from capsule_gym.envs.settings import make_settings

    counts: Counter[str] = Counter()
    failures: list[str] = []
    root = Path(tempfile.mkdtemp(prefix="fuzz-policy-"))
    base = root / "base"
    shutil.copytree(SHIPPED_A, base)
    (base / "meta.json").write_text(json.dumps(DOCS["meta.json"]))
    obs = np.zeros((2, 42), dtype=np.float32)

    def policy_file(json_file: Any, weights: Any, zipped: Any, which: int) -> None:
        counts["tried"] += 1
        run = root / f"p{counts['tried']}"
        shutil.copytree(base, run)
        if which == 0:
            (run / json_file[0]).write_text(json_file[1])
            label = f"{json_file[0]}: {show(json_file[2], 160)}"
        elif which == 1:
            (run / "policy.safetensors").write_bytes(weights)
            label = f"policy.safetensors: {weights[:80]!r}"
        else:
            run = run / "model.zip"
            run.write_bytes(zipped)
            label = f"model.zip: {zipped[:80]!r}"
        try:
            kw = policy_env_kwargs(run, duration_s=0.05, coil_ripple=False)
            ctl = PolicyController(run, make_settings(**kw))
            ctl.reset(2)
            ok = _finite(ctl.act(obs))
        except Exception as exc:  # noqa: BLE001 - every outcome is classified
            why = _is_clean_policy_error(exc)
            counts["clean error" if why is None else "failure"] += 1
            if why is not None:
                failures.append(f"{why}: {type(exc).__name__}: {str(exc)[:200]} <- {label}")
            return
        finally:
            shutil.rmtree(run.parent if which == 2 else run, ignore_errors=True)
        if which == 2 or not ok:
            counts["failure"] += 1
            failures.append(f"{'ran a bare zip' if ok else 'non-finite action'} <- {label}")
        else:
            counts["accepted"] += 1

    try:
        fixed_and_fresh(policy_file, 100, 40, json_file=tampered_json(),
                        weights=tampered_weights(), zipped=sb3_zips(),
                        which=st.sampled_from([0, 0, 0, 1, 2]))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    tally("policy files", counts, failures, {"clean error": 40, "accepted": 10})


# ------------------------------------------------------------------ the command line
#: option values: valid and cheap ones (short episodes, few of them), and invalid ones of
#: every kind (text, NaN, inf, beyond float, beyond int64, negative)
BAD_TEXT = ["x", "", "nan", "inf", "-1", "0", "1e400", "1" + "0" * 400, "1" + "0" * 5000,
            str(2 ** 64), "0x10", "1,2"]
CLI_OPTIONS: dict[str, Any] = {
    "--design": st.sampled_from(["A", "B", "C", "D", "", "a"]),
    "--speed-kmh": st.sampled_from(["600", "300.5", "999", "100", "1200", *BAD_TEXT]),
    "--duration-s": st.sampled_from(["0.05", "0.1", "0.02", "0.015", *BAD_TEXT]),
    "--seed": st.sampled_from(["0", "7", str(2 ** 32 - 1), "1.5", *BAD_TEXT]),
    "--irregularity": st.sampled_from(["paper", "none", "fra6", "bumpy", ""]),
    "--coil-ripple": st.sampled_from(["on", "off", "maybe"]),
    "--episodes": st.sampled_from(["1", "2", "10001", *BAD_TEXT]),
    "--config": st.sampled_from(["good", "huge", "digits", "list", "malformed", "nan",
                                 "missing"]),
}
CLI_COMMANDS: dict[str, tuple[str, ...]] = {
    "simulate": ("--design", "--speed-kmh", "--duration-s", "--seed", "--irregularity",
                 "--coil-ripple", "--config"),
    "equilibrium": ("--design", "--speed-kmh", "--config"),
    "modes": ("--design", "--speed-kmh", "--config"),
    "evaluate": ("--speed-kmh", "--duration-s", "--seed", "--irregularity", "--episodes",
                 "--config"),
}
CONFIG_TEXT = {"good": "vehicle:\n  carbody_mass_kg: 19000.0\n",
               "huge": "vehicle:\n  carbody_mass_kg: 1" + "0" * 400 + "\n",
               "digits": "vehicle:\n  carbody_mass_kg: 1" + "0" * 5000 + "\n",
               "list": "- 1\n- 2\n", "malformed": "vehicle: [1\n",
               "nan": "env:\n  reward:\n    force_weight: .nan\n"}


@st.composite
def command_lines(draw: Any) -> list[str]:
    command = draw(st.sampled_from(sorted(CLI_COMMANDS)))
    argv = [command]
    if command == "evaluate":
        argv += ["--policy", str(SHIPPED_A)]
    for opt in draw(st.lists(st.sampled_from(CLI_COMMANDS[command]), max_size=4, unique=True)):
        argv += [opt, draw(CLI_OPTIONS[opt])]
    if command in ("simulate", "evaluate") and "--duration-s" not in argv:
        argv += ["--duration-s", "0.05"]
    if command == "evaluate" and "--episodes" not in argv:
        argv += ["--episodes", "2"]
    return argv


def test_fuzz_command_line() -> None:
    """Every command line ends with status 0, or status 2 and one line on stderr naming
    the command; never a traceback or another status."""
    from capsule_gym.cli import main

    counts: Counter[str] = Counter()
    failures: list[str] = []
    root = Path(tempfile.mkdtemp(prefix="fuzz-cli-"))
    for name, text in CONFIG_TEXT.items():
        (root / f"{name}.yaml").write_text(text)

    def command_line(argv: list[str]) -> None:
        counts["tried"] += 1
        argv = [str(root / f"{a}.yaml") if prev == "--config" else a
                for prev, a in zip(["", *argv], argv, strict=False)]
        label = " ".join(a if len(a) < 40 else f"{a[:12]}...({len(a)})" for a in argv)
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main(argv)
                except SystemExit as exc:  # argparse's own errors
                    code = int(exc.code or 0)
        except Exception as exc:  # noqa: BLE001 - a traceback is the failure
            counts["failure"] += 1
            failures.append(f"{type(exc).__name__}: {str(exc)[:160]} <- {label}")
            return
        text = err.getvalue().strip()
        lines = [ln for ln in text.splitlines() if "note:" not in ln]
        if code == 0:
            counts["ok"] += 1
        elif code == 2 and len(lines) == 1 and lines[0].startswith("capsule-gym") \
                and len(lines[0]) < 600:
            counts["clean error"] += 1
        else:
            counts["failure"] += 1
            failures.append(f"status {code}, stderr {text[:300]!r} <- {label}")

    try:
        fixed_and_fresh(command_line, 40, 20, argv=command_lines())
    finally:
        shutil.rmtree(root, ignore_errors=True)
    tally("command line", counts, failures, {"ok": 5, "clean error": 20})
