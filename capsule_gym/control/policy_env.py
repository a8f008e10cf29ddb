"""What a policy was trained on (``meta.json``) and the env to run it in.

``meta.json`` records the algorithm, design, the env arguments it was trained with, the
resolved env settings it depends on (``env_settings``: design, observation and control mode,
control rate, actuator, reward and observation-scaling parameters) and all resolved env
parameters (``env_params``), the command that made it, and for a residual policy
(:mod:`capsule_gym.control.residual`) ``residual``: its base controller, scale and the LQR
weights it was trained on. :func:`read_meta` reads and checks it (:func:`check_meta`: a
record that contradicts itself is refused), :func:`policy_meta` writes its env part,
:func:`policy_env_kwargs` gives the env to run a policy in on a scenario, and
:func:`check_env_settings` refuses an env the policy was not trained for. For a bare SB3
``.zip`` the same keys come from the files around it (:func:`sb3_zip_meta`, read by
:mod:`.sb3_zip` without unpickling).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import ConfigError, from_dict, merge, show, to_dict, whole_int
from ..envs.settings import EnvParams, EnvSettings, make_settings
from ..envs.task import REWARD_RENAMED, renamed_fields
from .algorithms import ALGOS
from .policy_format import read_json
from .sb3_zip import is_sb3_zip, sb3_zip_algo, sb3_zip_files, zoo_env_kwargs


def read_meta(run: str | Path) -> dict[str, Any]:
    """``meta.json`` of a policy folder, with one-line errors; for an SB3 ``.zip`` file, the
    same keys as far as its files tell them (:func:`sb3_zip_meta`)."""
    if is_sb3_zip(run):
        return sb3_zip_meta(run)
    path = Path(run) / "meta.json"
    if not path.is_file():
        raise ConfigError(f"policy: {Path(run)} has no meta.json (train one with "
                          "capsule-gym train)")
    meta = read_json(path)
    check_meta(path, meta)
    return meta


#: meta.json's keys that must hold a JSON object if present
_META_OBJECTS: tuple[str, ...] = ("env_kwargs", "env_settings", "env_params")


def check_meta(path: str | Path, meta: Mapping[str, Any]) -> EnvSettings:
    """Check a policy's ``meta.json`` (already read as ``meta``) before anything runs on it;
    return the env settings its ``env_kwargs`` resolve to.

    One-line :class:`ConfigError` naming the file and the field, for: a key that must be a
    JSON object and is not (``env_kwargs``, ``env_settings``, ``env_params`` and its
    sections), an ``env_kwargs`` entry that is no env argument or whose value the env
    refuses (the env's own checks, :func:`~capsule_gym.envs.settings.make_settings`), an
    ``algo``, ``design``, ``observation`` or ``control`` that is not a known name, and a
    record that contradicts itself: the labels ``design``, ``observation``, ``control``
    against what ``env_kwargs`` resolve to and against ``env_settings``, and the actuator
    and observation-scaling parameters of ``env_params`` against ``env_settings`` (the env a
    policy runs in is built from ``env_kwargs`` and ``env_params``; a label edited alone
    would name a design the policy does not run on).
    """
    from ..envs.settings import ENV_ARGUMENTS, load_env_params

    where = f"policy: {Path(path)}"

    def bad(field: str, why: str) -> ConfigError:
        return ConfigError(f"{where}: {field}: {why}")

    for key in _META_OBJECTS:
        if key in meta and not isinstance(meta[key], Mapping):
            raise bad(key, f"expected a JSON object, got {show(meta[key])}")
    kw = dict(meta.get("env_kwargs") or {})
    unknown = sorted(str(k) for k in kw if k not in ENV_ARGUMENTS)
    if unknown:
        raise bad(f"env_kwargs.{unknown[0]}", "unknown env argument; allowed: "
                  + ", ".join(ENV_ARGUMENTS))
    if "algo" in meta and meta["algo"] not in ALGOS:
        raise bad("algo", f"{show(meta['algo'])} is not allowed; allowed values: "
                  + ", ".join(ALGOS))
    for key in ("design", "observation", "control"):
        if key in meta and not isinstance(meta[key], str):
            raise bad(key, f"expected a name, got {show(meta[key])}")
    if "obs_dim" in meta:
        try:
            whole_int(meta["obs_dim"], "obs_dim")
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    params = meta.get("env_params") or {}
    for sec, val in params.items():
        if not isinstance(val, Mapping):
            raise bad(f"env_params.{sec}", f"expected a JSON object, got {show(val)}")
    try:
        # the env the policy is run in: its recorded arguments, its own observation mode
        run_kw = {**kw, **({"observation": meta["observation"]} if "observation" in meta
                           else {})}
        settings = make_settings(**run_kw)
    except ConfigError as exc:
        raise ConfigError(f"{where}: env_kwargs.{exc}") from None
    rec = current_record(meta.get("env_settings") or {}, where)
    for key in ("design", "observation", "control"):
        have = getattr(settings, key)
        for field, want in ((key, meta.get(key)), (f"env_settings.{key}", rec.get(key))):
            if want is not None and want != have:
                raise bad(field, f"{show(want)}, but env_kwargs give {key}={have!r} (the "
                          "record contradicts itself: an edited or mixed-up file)")
    if params:
        current = to_dict(load_env_params())
        restored = {sec: {k: v for k, v in params[sec].items() if k in current.get(sec, {})}
                    for sec in POLICY_SECTIONS if isinstance(params.get(sec), Mapping)}
        try:  # the values the policy runs with: the env's own checks
            from_dict(EnvParams, merge(current, restored), "env_params")
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        for sec, values in restored.items():
            for k, v in values.items():
                dotted = f"env.{sec}.{k}"
                if dotted in rec and rec[dotted] != v:
                    raise bad(f"env_params.{sec}.{k}", f"{show(v)} differs from "
                              f"env_settings.{dotted} = {show(rec[dotted])} (an edited file)")
    return settings


def sb3_zip_meta(path: str | Path) -> dict[str, Any]:
    """``meta.json``'s keys for a bare SB3 zip: ``algo`` (from the zip), ``env_kwargs``
    (from a ``meta.json`` beside it, else rl_zoo3's ``config.yml``, else the defaults), and
    the ``design``, ``observation`` and ``control`` they resolve to."""
    files = sb3_zip_files(path)
    if files["meta"] is not None:
        meta = read_meta(Path(path).parent)
    else:
        meta = {"env_kwargs": zoo_env_kwargs(files)}
    meta["algo"] = sb3_zip_algo(path)
    settings = check_meta(files["meta"] or path, meta)
    for key in ("design", "observation", "control"):
        meta.setdefault(key, getattr(settings, key))
    return meta


# ------------------------------------------------------------------ env settings of a policy

def env_settings_record(settings: EnvSettings) -> dict[str, Any]:
    """The resolved env settings a policy depends on, flattened to dotted names.

    Recorded in ``meta.json`` (``env_settings``) at training time and compared by
    :class:`~.policy.PolicyController` with the env it is asked to run in: design,
    observation and control mode, control rate, and every actuator, reward and
    observation-scaling parameter. JSON-normalised (tuples become lists) so that a record
    read back from ``meta.json`` compares equal.
    """
    rec: dict[str, Any] = {"design": settings.design, "observation": settings.observation,
                           "control": settings.control, "control_hz": settings.control_hz}
    for section in ("actuator", "reward", "observation"):
        for key, val in to_dict(getattr(settings.env, section)).items():
            rec[f"env.{section}.{key}"] = val
    return dict(json.loads(json.dumps(rec)))


#: the former dotted names of ``env_settings`` (reward fields renamed since): former -> current
RECORD_RENAMED: dict[str, str] = {f"env.reward.{old}": f"env.reward.{new}"
                                  for old, new in REWARD_RENAMED.items()}


def current_record(rec: Mapping[str, Any], where: str) -> dict[str, Any]:
    """A recorded ``env_settings`` (:func:`env_settings_record`) under the current names: a
    ``meta.json`` written before a reward field was renamed (``env.reward.acc_scale_m_s2``,
    now ``env.reward.comfort_knee_m_s2``) is compared field for field as it was meant.
    Both names with different values: a one-line :class:`ConfigError` (``where`` first)."""
    try:
        return renamed_fields(rec, "env_settings", RECORD_RENAMED)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def policy_meta(settings: EnvSettings, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The env part of ``meta.json``: the env arguments, the settings a policy depends on
    (:func:`env_settings_record`), the scenario it was trained on and every resolved env
    parameter (``env_params``, the ``env`` section of ``configs/env.yaml`` as resolved)."""
    return {
        "observation": settings.observation, "control": settings.control,
        "env_kwargs": json.loads(json.dumps(dict(env_kwargs), default=str)),
        "env_settings": {**env_settings_record(settings),
                         "speed_kmh": list(settings.speed_kmh),
                         "duration_s": settings.duration_s,
                         "coil_ripple": settings.coil_ripple},
        "env_params": json.loads(json.dumps(to_dict(settings.env))),
    }


#: sections of the env parameters that define what a policy sees and does (its observation
#: scaling and its actuators): restored from ``meta.json`` to run it, and checked on load
POLICY_SECTIONS: tuple[str, ...] = ("actuator", "observation")


#: sections of the env parameters that score an episode: a policy runs with the scenario's
#: (:func:`policy_env_kwargs`), not with those its training config set
SCENARIO_SECTIONS: tuple[str, ...] = ("reward", "limits", "sensors")


def policy_env_kwargs(run: str | Path, *, as_trained: bool = False, **scenario: Any
                      ) -> dict[str, Any]:
    """Env arguments to run the policy in ``run`` on ``scenario`` (speed, duration, guideway,
    ripple, ...).

    The env arguments it was trained with, the scenario's on top, always its own
    observation mode, and the actuator and observation-scaling parameters it was trained
    with (from ``env_params`` of ``meta.json``, so that a later edit of ``configs/env.yaml``
    does not change what the policy sees and does; keys the current schema no longer has are
    left out). The reward, limits and sensors stay the scenario's (``configs/env.yaml``, or
    the scenario's ``config``), so that every controller of a benchmark is scored alike: the
    ``config`` recorded at training (``env_kwargs`` of ``meta.json``, e.g. an older env id's
    reward preset) loses its ``env`` sections :data:`SCENARIO_SECTIONS`.

    Parameters
    ----------
    run : str or Path
        The policy folder (``meta.json``).
    as_trained : bool, optional
        Keep the recorded ``config`` whole (its reward, limits and sensors): the training
        env's scoring, as :func:`~capsule_gym.control.selection.select_best` validates with.
    **scenario
        Env arguments that replace the recorded ones (a ``config`` among them replaces the
        recorded config).

    Returns
    -------
    dict
        Keyword arguments of the env (``gym.make``, ``make_settings``).
    """
    from ..envs.params import load_env_params

    meta = read_meta(run)
    recorded = dict(meta.get("env_kwargs", {}))
    own = recorded.get("config")
    if not as_trained and isinstance(own, Mapping) and isinstance(own.get("env"), Mapping):
        env = {k: v for k, v in own["env"].items() if k not in SCENARIO_SECTIONS}
        recorded["config"] = {**own, "env": env}
    kw = {**recorded, **scenario, "observation": meta.get("observation", "full")}
    params = meta.get("env_params")
    config = kw.get("config")
    if isinstance(params, Mapping) and (config is None or isinstance(config, Mapping)):
        current = to_dict(load_env_params())
        restored = {sec: {k: v for k, v in params[sec].items() if k in current[sec]}
                    for sec in POLICY_SECTIONS if isinstance(params.get(sec), Mapping)}
        config = dict(config or {})
        config["env"] = merge(restored, config.get("env") or {})
        kw["config"] = config
    return kw


def check_env_settings(run: str | Path, meta: Mapping[str, Any], settings: EnvSettings,
                       check_reward: bool = False) -> None:
    """Refuse (one line naming the setting) an env whose settings differ from the policy's:
    design, observation and control mode, control rate, actuator and observation-scaling
    parameters; with ``check_reward`` also the reward parameters (the reward does not change
    what a deterministic policy does, and a benchmark scores every controller with one
    reward, so it is not checked by default)."""
    rec = meta.get("env_settings")
    if isinstance(rec, Mapping):
        rec = current_record(rec, f"policy: {Path(run)}")
    have = env_settings_record(settings)
    sections = (*POLICY_SECTIONS, *(("reward",) if check_reward else ()))
    if isinstance(rec, Mapping):
        keys = [k for k in have if k in rec
                and (not k.startswith("env.") or k.split(".")[1] in sections)]
        want = dict(rec)
    else:  # a folder from before env_settings were recorded
        keys = ["design", "observation", "control"]
        want = {k: meta.get(k) for k in keys}
    for key in keys:
        if want[key] != have[key]:
            raise ConfigError(f"policy: {Path(run)} was trained for {key}={want[key]!r}, "
                              f"the environment has {key}={have[key]!r}")


def settings_of(run: str | Path, **scenario: Any) -> EnvSettings:
    """The env settings to run the policy in ``run`` on ``scenario``."""
    return make_settings(**policy_env_kwargs(run, **scenario))
