"""Tampered, mixed-up and hostile policy files (issue 32, items 5, 6, 8): each is refused
before anything runs on it, with one line naming the file and the field, never a traceback.

The reference for "what must be refused" is the file format itself (docs/policies.md): a
field of the wrong JSON type, a list of the wrong length, a number that no float holds, a
record that contradicts itself, weights that are not finite, a zip whose directory
announces more than a metadata entry can hold.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from capsule_gym.cli import main
from capsule_gym.config import ConfigError
from capsule_gym.control.policy_env import read_meta
from capsule_gym.control.policy_format import (
    METADATA_MAX_BYTES,
    POLICY_FILE,
    WEIGHTS_FILE,
    shipped_policy_dir,
)

SHIPPED = shipped_policy_dir() / "A"
HUGE = 10 ** 400  # JSON and YAML read it exactly; no float holds it


def _copy(tmp: Path, name: str = "p") -> Path:
    dst = tmp / name
    shutil.copytree(SHIPPED, dst)
    return dst


def _edit(folder: Path, file: str, change: Callable[[dict[str, Any]], Any]) -> None:
    data = json.loads((folder / file).read_text())
    change(data)
    (folder / file).write_text(json.dumps(data))


def _set(*keys: Any, value: Any) -> Callable[[dict[str, Any]], None]:
    def change(d: dict[str, Any]) -> None:
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return change


def _evaluate(folder: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str]:
    rc = main(["evaluate", "--policy", str(folder), "--episodes", "2", "--duration-s", "0.1",
               *extra])
    return rc, capsys.readouterr().err.strip()


#: (case, file, change, the field the error must name)
TAMPERED: list[tuple[str, str, Callable[[dict[str, Any]], Any], str]] = [
    ("env_kwargs a string", "meta.json", _set("env_kwargs", value="abc"), "env_kwargs"),
    ("env_kwargs a list", "meta.json", _set("env_kwargs", value=[1, 2]), "env_kwargs"),
    ("env_kwargs null", "meta.json", _set("env_kwargs", value=None), "env_kwargs"),
    ("env_kwargs unknown key", "meta.json", _set("env_kwargs", "bogus", value=1),
     "env_kwargs.bogus"),
    ("config a list", "meta.json", _set("env_kwargs", "config", value=[1]), "config"),
    ("config.env a list", "meta.json", _set("env_kwargs", "config", value={"env": [1]}),
     "config.env"),
    ("force 1e300", "meta.json",
     _set("env_params", "actuator", "vertical_force_max_kN", value=1e300),
     "env_params.actuator.vertical_force_max_kN"),
    ("force beyond float", "meta.json",
     _set("env_params", "actuator", "vertical_force_max_kN", value=HUGE),
     "env_params.actuator.vertical_force_max_kN"),
    ("speed beyond float", "meta.json", _set("env_kwargs", "speed_kmh", value=HUGE),
     "speed_kmh"),
    ("env_params a string", "meta.json", _set("env_params", value="x"), "env_params"),
    ("env_settings a list", "meta.json", _set("env_settings", value=[1]), "env_settings"),
    ("algo unknown", "meta.json", _set("algo", value=5), "algo"),
    ("design label edited", "meta.json", _set("design", value="B"), "design"),
    ("observation label edited", "meta.json", _set("observation", value="sensors"),
     "observation"),
    ("residual a string", "meta.json", _set("residual", value="x"), "residual"),
    ("obs_dim of meta.json edited", "meta.json", _set("obs_dim", value=41), "obs_dim"),
    ("normalisation mean short", POLICY_FILE, _set("normalization", "mean", value=[0.0] * 5),
     "normalization.mean"),
    ("normalisation mean a string", POLICY_FILE, _set("normalization", "mean", value="x"),
     "normalization.mean"),
    ("normalisation mean nested", POLICY_FILE,
     _set("normalization", "mean", value=[[1.0]] * 42), "normalization.mean[0]"),
    ("normalisation var negative", POLICY_FILE,
     _set("normalization", "var", value=[-1.0] * 42), "normalization.var"),
    ("normalisation epsilon a string", POLICY_FILE, _set("normalization", "epsilon",
                                                         value="x"), "normalization.epsilon"),
    ("normalisation clip null", POLICY_FILE, _set("normalization", "clip_obs", value=None),
     "normalization.clip_obs"),
    ("normalisation a list", POLICY_FILE, _set("normalization", value=[1]), "normalization"),
    ("action bounds short", POLICY_FILE, _set("action_low", value=[-1.0]), "action_low"),
    ("action bounds a string", POLICY_FILE, _set("action_high", value="x"), "action_high"),
    ("action dtype unknown", POLICY_FILE, _set("action_dtype", value="foo"), "action_dtype"),
    # the fuzz test's seeds 127607137 and 3246018707: rescaled, the action was infinite
    ("action bound 1e300", POLICY_FILE, _set("action_low", value=[-1e300] * 6), "action_low"),
    ("action bound beyond float32", POLICY_FILE, _set("action_high", value=[5e45] * 6),
     "action_high"),
    ("obs_dim a string", POLICY_FILE, _set("obs_dim", value="x"), "obs_dim"),
    ("obs_dim beyond float", POLICY_FILE, _set("obs_dim", value=HUGE), "obs_dim"),
    ("layer size beyond float", POLICY_FILE, _set("layers", 0, "in", value=HUGE),
     "layers[0].in"),
    ("layers a string", POLICY_FILE, _set("layers", value="x"), "layers"),
]


@pytest.mark.parametrize("case,file,change,field", TAMPERED, ids=[t[0] for t in TAMPERED])
def test_a_tampered_policy_file_is_one_line_naming_file_and_field(
        case: str, file: str, change: Callable[[dict[str, Any]], Any], field: str,
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = _copy(tmp_path)
    _edit(folder, file, change)
    rc, err = _evaluate(folder, capsys)
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert str(folder / file) in err, err
    assert f"{field}:" in err or f"{field}=" in err or f"{field} " in err, err


def test_an_edited_design_label_is_not_a_design(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """A design A policy whose label says B: asking for design B must not run it (on A's
    env, under B's name); the shipped one runs under its own."""
    folder = _copy(tmp_path)
    _edit(folder, "meta.json", _set("design", value="B"))
    rc, err = _evaluate(folder, capsys, "--design", "B")
    assert rc == 2 and "meta.json: design: 'B'" in err, err


def test_nan_weights_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from safetensors.numpy import load_file, save_file

    folder = _copy(tmp_path)
    tensors = load_file(str(folder / WEIGHTS_FILE))
    tensors["layer2.weight"][3, 5] = float("nan")
    save_file(tensors, str(folder / WEIGHTS_FILE))
    rc, err = _evaluate(folder, capsys)
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert f"{folder / WEIGHTS_FILE}: tensor 'layer2.weight' holds NaN" in err, err


def test_a_network_of_another_output_size_is_refused(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """policy.json says 5 actions; its network gives 6 and the env takes 6."""
    folder = _copy(tmp_path)
    _edit(folder, POLICY_FILE, lambda d: d.update(action_dim=5, action_low=[-1.0] * 5,
                                                  action_high=[1.0] * 5))
    rc, err = _evaluate(folder, capsys)
    assert rc == 2 and f"{folder / POLICY_FILE}: layers:" in err, err


def test_a_json_integer_too_long_to_read_is_one_line(tmp_path: Path) -> None:
    folder = _copy(tmp_path)
    text = (folder / "meta.json").read_text().replace('"seed": 0', '"seed": 1' + "0" * 5000)
    (folder / "meta.json").write_text(text)
    with pytest.raises(ConfigError, match=r"meta.json is corrupt \(an integer too long"):
        read_meta(folder)


# ------------------------------------------------------------------ zips and sizes (item 6)

def _bomb(path: Path, size: int) -> Path:
    """An SB3-looking zip whose ``data`` entry inflates to ``size`` bytes (spaces: valid
    JSON whitespace, compressed ~1000:1)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf, \
            zf.open("data", "w", force_zip64=True) as fh:
        chunk = b" " * 2 ** 20
        for _ in range(size // len(chunk)):
            fh.write(chunk)
    return path


def test_a_zip_bomb_is_refused_from_its_directory(tmp_path: Path) -> None:
    """64 MiB of 'data' in a ~64 kB zip: refused (naming the entry and the cap) with less
    memory than the entry holds; the old reader inflated it whole first."""
    bomb = _bomb(tmp_path / "model.zip", 64 * 2 ** 20)
    assert bomb.stat().st_size < 2 ** 20
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError) as exc:
            read_meta(bomb)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(exc.value)
    assert "'data' entry is 67,108,864 bytes" in msg and f"{METADATA_MAX_BYTES:,}" in msg, msg
    assert peak < 8 * 2 ** 20, f"{peak / 2 ** 20:.1f} MiB used to refuse it"


def test_an_oversized_meta_json_is_refused_before_it_is_read(tmp_path: Path) -> None:
    folder = _copy(tmp_path)
    meta = (folder / "meta.json").read_text()
    (folder / "meta.json").write_text(meta + " " * (METADATA_MAX_BYTES + 1))
    with pytest.raises(ConfigError, match=r"meta.json is [\d,]+ bytes; allowed: at most"):
        read_meta(folder)


# ------------------------------------------------------------------ --init-policy (item 8)

def test_a_missing_init_policy_fails_before_torch_is_imported(tmp_path: Path) -> None:
    code = ("import sys; from capsule_gym.cli import main; "
            f"rc = main(['train', '--algo', 'td3', '--out', {str(tmp_path / 'r')!r}, "
            "'--init-policy', 'no/such/policy', '--no-progress']); "
            "print('torch' in sys.modules); sys.exit(rc)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    err = res.stderr.strip()
    assert res.returncode == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("capsule-gym train: error: init") and "no/such/policy" in err, err
    assert res.stdout.strip() == "False"


def test_a_missing_init_policy_fails_before_torch_in_python(tmp_path: Path) -> None:
    """train(init_policy=...) from Python: the same check, before torch is imported."""
    code = ("import sys; from capsule_gym.config import ConfigError; "
            "from capsule_gym.control.training import train\n"
            "try:\n"
            f"    train('td3', 'A', {str(tmp_path / 'r')!r}, init_policy='no/such/policy')\n"
            "except ConfigError as exc:\n"
            "    print(exc); print('torch' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.stdout.splitlines() == [
        "init_policy: no/such/policy: no such folder; allowed: a policy folder in the safe "
        "format (policy.json, policy.safetensors, meta.json), e.g. policies/A", "False"], \
        res.stdout + res.stderr


@pytest.fixture
def no_envs(monkeypatch: pytest.MonkeyPatch) -> None:
    """train() fails loudly if it gets as far as building an env."""
    from capsule_gym.control import training

    def _built(*a: Any, **k: Any) -> Any:
        raise AssertionError("the envs were built before the init policy was checked")

    monkeypatch.setattr(training, "_make_envs", _built)


@pytest.mark.parametrize("algo,conf,init,match", [
    ("td3", "A", "B", r"policies/B was trained for design='B'; this run trains design='A'"),
    ("td3", None, "A", r"policies/A is a residual policy; this run trains a plain one"),
    ("sac", None, "A", r"policies/A was trained with 'td3'; this run trains 'sac'"),
    ("td3", "A", "A_sensors", r"A_sensors was trained for observation='sensors'; this run "
                              r"trains observation='full'"),
    ("td3", "A_preview", "A", r"policies/A was trained for observation='full'; this run "
                              r"trains observation='full_preview'"),
])
def test_an_init_policy_of_another_kind_is_refused_before_any_env(
        algo: str, conf: str | None, init: str, match: str, tmp_path: Path,
        no_envs: None) -> None:
    from capsule_gym.control.training import train

    conf_file = None if conf is None else shipped_policy_dir() / conf / "config.yml"
    with pytest.raises(ConfigError, match=match):
        train(algo, "A", tmp_path / "r", conf_file=conf_file,
              init_policy=shipped_policy_dir() / init, progress_bar=False, select=False)


def test_an_init_policy_must_be_in_the_safe_format(tmp_path: Path, no_envs: None) -> None:
    from capsule_gym.control.training import train

    folder = _copy(tmp_path)
    (folder / WEIGHTS_FILE).unlink()
    with pytest.raises(ConfigError, match="init_policy: .* is not a policy folder in the safe"):
        train("td3", "A", tmp_path / "r", conf_file=SHIPPED / "config.yml",
              init_policy=folder, progress_bar=False, select=False)


def test_a_meta_json_of_another_policy_is_refused(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """Design B's meta.json in design A's folder is consistent in itself and the networks
    have the same shapes; its record of the weights' SHA-256 is what tells."""
    import hashlib

    folder = _copy(tmp_path)
    shutil.copyfile(shipped_policy_dir() / "B" / "meta.json", folder / "meta.json")
    digest = hashlib.sha256((folder / WEIGHTS_FILE).read_bytes()).hexdigest()
    assert json.loads((folder / "meta.json").read_text())["weights_sha256"] != digest
    rc, err = _evaluate(folder, capsys)
    assert rc == 2 and f"{folder / 'meta.json'}: weights_sha256:" in err, err
    rc, err = _evaluate(SHIPPED, capsys)  # the shipped one matches its own record
    assert rc == 0, err
