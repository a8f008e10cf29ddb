"""The command line as a user meets it: JSON shapes, and one-line errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from capsule_gym.config import ConfigError
from capsule_gym.physics.params import load_model_config
from capsule_gym.studies.simulate import simulate


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "capsule_gym", *args], capture_output=True,
                          text=True, timeout=300)


def test_forces_json_rows() -> None:
    r = run("forces", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert {"design", "quantity", "paper", "model", "rel_error"} <= set(rows[0])
    names = {(x["design"], x["quantity"]) for x in rows}
    assert ("A", "levitation_force_kN@z=-0.04") in names
    assert ("C", "guidance_ripple_kN") in names


def test_equilibrium_json() -> None:
    r = run("equilibrium", "--design", "A", "--speed-kmh", "300", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["running_height_front_bogie_mm"] == pytest.approx(-59.1, abs=0.1)
    assert out["liftoff_speed_kmh"] == pytest.approx(132.9, abs=0.1)


def test_modes_json() -> None:
    r = run("modes", "--design", "A", "--speed-kmh", "600", "--json")
    assert r.returncode == 0, r.stderr
    ms = json.loads(r.stdout)
    assert len(ms) == 15
    assert all({"frequency_hz", "damping_ratio", "dominant_dof"} <= set(m) for m in ms)
    assert all(m["damping_ratio"] > 0 for m in ms)


def test_simulate_writes_summary_and_matches_api(tmp_path: Path) -> None:
    r = run("simulate", "--design", "B", "--speed-kmh", "450", "--duration-s", "2",
            "--seed", "5", "--irregularity", "fra6", "--out", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    summ = json.loads(r.stdout)
    assert json.loads((tmp_path / "summary.json").read_text()) == summ
    for key in ("dt_s", "substeps", "rms", "peak"):
        assert key in summ
    assert set(summ["rms"]) == {
        "bogie_front_vertical_mm", "bogie_front_lateral_mm", "bogie_rear_vertical_mm",
        "bogie_rear_lateral_mm", "carbody_vertical_acc_mm_s2", "carbody_lateral_acc_mm_s2"}
    api = simulate("B", 450.0, 2.0, 5, "fra6")
    assert api.summary["rms"] == summ["rms"]
    lines = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert lines[0].startswith("t_s,bogie_front_vertical_mm")
    assert len(lines) == 1 + 200


BAD = [
    (["simulate", "--design", "D"], "argument --design: invalid choice: 'D' (choose from 'A', "
                                    "'B', 'C')"),
    (["simulate", "--speed-kmh", "nan"], "speed_kmh: nan is not a positive finite speed"),
    (["simulate", "--speed-kmh", "inf"], "speed_kmh: inf is not a positive finite speed"),
    (["modes", "--speed-kmh", "0"], "speed_kmh: 0.0 is not a positive finite speed"),
    (["equilibrium", "--speed-kmh", "100"], "below the lift-off speed 132.9 km/h"),
    (["equilibrium", "--speed-kmh", "1200"], "above the fits' valid range 1000 km/h"),
    (["simulate", "--irregularity", "bumpy"], "argument --irregularity: invalid choice: 'bumpy' "
                                              "(choose from 'none', 'fra1'"),
    (["simulate", "--duration-s", "-1"], "argument --duration-s"),
    (["simulate", "--speed-kmh", "fast"], "argument --speed-kmh"),
]


@pytest.mark.parametrize("args,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_one_line_error(args: list[str], message: str) -> None:
    r = run(*args)
    assert r.returncode == 2
    err = r.stderr.strip()
    assert "\n" not in err and "Traceback" not in err, err
    assert message in err


@pytest.mark.parametrize("yaml_text,message", [
    ("vehicle:\n  bogie_mas_kg: 3\n", "vehicle.bogie_mas_kg: unknown key; allowed keys:"),
    ("vehicle:\n  bogie_mass_kg: heavy\n", "vehicle.bogie_mass_kg: expected a number"),
    ("vehicle:\n  bogie_mass_kg: -3\n", "vehicle.bogie_mass_kg: must be a positive"),
    ("vehicle: [1, 2\n", "malformed YAML"),
    ("simulation:\n  force_law: magic\n", "allowed values: 'force', 'deviation'"),
    ("carbody: {}\n", "config.carbody: unknown key; allowed keys: design, vehicle, simulation"),
])
def test_bad_config_file(tmp_path: Path, yaml_text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml_text)
    r = run("modes", "--config", str(path))
    assert r.returncode == 2
    err = r.stderr.strip()
    assert "\n" not in err and "Traceback" not in err, err
    assert message in err
    with pytest.raises(ConfigError):
        load_model_config("A", path)


def test_bad_input_through_the_api() -> None:
    with pytest.raises(ConfigError, match="design"):
        simulate("Z")
    with pytest.raises(ConfigError, match="lift-off"):
        simulate("A", 120.0)
    with pytest.raises(ConfigError, match="duration_s"):
        simulate("A", 600.0, float("nan"))
    with pytest.raises(ConfigError, match="seed"):
        simulate("A", 600.0, 1.0, -1)
    with pytest.raises(ConfigError, match="irregularity"):
        simulate("A", 600.0, 1.0, 0, "nope")


# --- issue 11: every command checks its arguments and --out before any work ------------------

def main_run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``capsule-gym argv`` in process: (exit status, stderr). argparse errors exit."""
    from capsule_gym.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err.strip()


def _bad_cli_cases(tmp: Path) -> list[tuple[list[str], str]]:
    afile = tmp / "afile"
    afile.write_text("x")
    unwritable = "/proc/capsule-gym-out"  # no folder can be made there, even by root
    small = ["--designs", "A", "--speeds-kmh", "600", "--episodes", "2", "--duration-s", "1"]
    return [
        (["simulate", "--duration-s", "1e9"], "duration_s: 1e+09 s needs"),
        (["simulate", "--duration-s", "0.015"], "whole number of intervals"),
        (["simulate", "--duration-s", "1", "--out", str(afile)], "--out: "),
        (["simulate", "--duration-s", "1", "--out", f"{afile}/sub"], "is a file"),
        (["simulate", "--duration-s", "1", "--out", unwritable], "--out: cannot write"),
        (["reproduce", "--out", str(afile)], "is an existing file"),
        (["benchmark", "--out", str(afile), *small], "is an existing file"),
        (["benchmark", "--out", unwritable, *small], "--out: cannot write"),
        (["benchmark", "--controllers", "pid", "--out", str(tmp / "b")],
         "controllers: 'pid' is not known; allowed values: passive, skyhook, lqr, "
         "preview_lqr, policy, policy_preview"),
        (["benchmark", "--full", "--scenarios", "paper", "--out", str(tmp / "b")],
         "full: runs every controller on every scenario; drop --controllers and --scenarios"),
        (["benchmark", "--speeds-kmh", "100", "--out", str(tmp / "b")], "lift-off"),
        (["benchmark", "--duration-s", "0.015", "--out", str(tmp / "b")], "duration_s"),
        (["benchmark", "--episodes", "0", "--out", str(tmp / "b")], "argument --episodes"),
        (["hpo", "--algo", "bogus"], "argument --algo: invalid choice: 'bogus'"),
        (["hpo", "--trials", "0"], "argument --trials: expected a positive integer"),
        (["hpo", "--timesteps", "0"], "argument --timesteps: expected a positive integer"),
        (["hpo", "--storage", "nonsense", "--out", str(tmp / "h")], "storage: not a SQLAlchemy"),
        (["hpo", "--storage", "foo://x", "--out", str(tmp / "h")], "unknown database dialect"),
        (["hpo", "--out", str(afile)], "--out: "),
        (["train", "--eval-freq", "0"], "argument --eval-freq: expected a positive integer"),
        (["train", "--eval-episodes", "0"], "argument --eval-episodes"),
        (["train", "--timesteps", "0"], "argument --timesteps"),
        (["train", "--algo", "a2c"], "argument --algo: invalid choice"),
        (["train", "--out", str(afile)], "--out: "),
        (["sweep", "--out", str(afile)], "--out: "),
    ]


def test_bad_cli_input_ends_in_one_line_before_any_work(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = _bad_cli_cases(tmp_path)
    for argv, message in cases:
        code, err = main_run(argv, capsys)
        assert code == 2, (argv, err)
        assert "\n" not in err and "Traceback" not in err, (argv, err)
        assert message in err, (argv, err)
    # before any work: no benchmark episode ran, no result file was written
    assert not list(tmp_path.rglob("*.csv")) and not list(tmp_path.rglob("*.json"))
    assert len(cases) >= 15


def test_bad_storage_password_never_shown(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code, err = main_run(["hpo", "--storage", "postgresql://u:s3cr3t@127.0.0.1:1/db", "--out",
                          str(tmp_path / "h"), "--trials", "1", "--timesteps", "64"], capsys)
    assert code == 2 and "\n" not in err, err
    assert "storage" in err and "s3cr3t" not in err


def test_cli_algos_are_the_trainers() -> None:
    from capsule_gym.cli import ALGOS
    from capsule_gym.control.algorithms import ALGOS as TRAINED

    assert ALGOS == TRAINED


#: a process half-way through an atomic write (capsule_gym.io): it has written b"half"
#: into its temporary, says "ready", and finishes when it reads a line
_MID_WRITE = (
    "import sys; from pathlib import Path; import capsule_gym.io as io\n"
    "def writer(fh):\n"
    "    fh.write(b'half'); fh.flush(); print('ready', flush=True); sys.stdin.readline()\n"
    "    fh.write(b' and done')\n"
    "io._write_with(Path(sys.argv[1]), writer)\n")


def _mid_write(path: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, "-c", _MID_WRITE, str(path)], text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return proc


def test_out_check_removes_only_the_temporaries_of_killed_writers(tmp_path: Path) -> None:
    """``check_out`` (what every command writing into a folder runs at start-up) deleted
    every ``.*.tmp``: a user's ``.draft.tmp`` (the issue's probe) and the temporary of a
    running training's checkpoint, which then failed. Now it removes the temporary of a
    writer killed mid-write (kill -9), and nothing else; the running writer completes."""
    import signal

    from capsule_gym.cli import check_out

    user = [tmp_path / ".draft.tmp", tmp_path / ".notes.x1y2.tmp", tmp_path / "report.md"]
    for f in user:
        f.write_text(f.name)
    killed = _mid_write(tmp_path / "fig20_A.png")
    killed.send_signal(signal.SIGKILL)
    killed.wait(timeout=60)
    (left,) = [p for p in tmp_path.iterdir() if p.name.startswith(".fig20_A.png.")]
    running = _mid_write(tmp_path / "model_256_steps.zip")
    try:
        (tmp,) = [p for p in tmp_path.iterdir() if p.name.startswith(".model_256_steps.zip.")]
        check_out(tmp_path)
        assert not left.exists()
        assert all(f.read_text() == f.name for f in user)
        assert tmp.read_bytes() == b"half"
    finally:
        running.communicate("go\n", timeout=60)
    assert running.returncode == 0
    assert (tmp_path / "model_256_steps.zip").read_bytes() == b"half and done"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["model_256_steps.zip", *(f.name for f in user)])


def test_temporaries_of_this_process_and_other_machines_are_not_stale(tmp_path: Path
                                                                       ) -> None:
    """A temporary named after this process (a write in progress in another thread), or
    after a process of another machine (a shared folder: not checkable here), is kept."""
    import os

    from capsule_gym.io import HOST, is_stale_temporary

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    assert is_stale_temporary(tmp_path / f".a.zip.{HOST}.{gone.pid}.x1y2ab_c.tmp")
    assert not is_stale_temporary(tmp_path / f".a.zip.{HOST}.{os.getpid()}.x1y2ab_c.tmp")
    assert not is_stale_temporary(tmp_path / f".a.zip.{HOST}.{os.getppid()}.x1y2ab_c.tmp")
    assert not is_stale_temporary(tmp_path / f".a.zip.other-host.{gone.pid}.x1y2ab_c.tmp")
    assert not is_stale_temporary(tmp_path / ".draft.tmp")


def test_benchmark_policy_alone_adds_the_passive_reference(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--controllers skyhook` alone: passive is added (the targets and the comparison
    need it) instead of a KeyError after all runs."""
    import capsule_gym.studies.benchmark as bm

    seen: dict[str, object] = {}

    def fake(out: object, **kw: object) -> dict[str, object]:
        seen.update(kw)
        return {"md": Path(str(out)) / "benchmark.md"}

    monkeypatch.setattr(bm, "run_benchmark", fake)
    code, err = main_run(["benchmark", "--controllers", "skyhook", "--designs", "A",
                          "--speeds-kmh", "600", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    assert seen["controllers"] == ["passive", "skyhook"]
    assert "added passive" in err


HUGE_TEXT = "1" + "0" * 400  # no float holds it; as a count, it runs forever


@pytest.mark.parametrize("argv,option", [
    (["evaluate", "--policy", "policies/A", "--episodes", HUGE_TEXT], "--episodes"),
    (["benchmark", "--episodes", HUGE_TEXT, "--out", "never"], "--episodes"),
    (["train", "--timesteps", HUGE_TEXT, "--out", "never"], "--timesteps"),
    (["train", "--seed", HUGE_TEXT, "--out", "never"], "--seed"),
    (["simulate", "--seed", str(2 ** 32)], "--seed"),
    (["simulate", "--duration-s", HUGE_TEXT], "--duration-s"),
])
def test_numbers_past_their_range_are_one_short_line(argv: list[str], option: str,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    """Counts beyond what a run can hold (an evaluate of 10**400 episodes ran until killed;
    train's 10**400 steps ended in SB3's OverflowError, a 64-bit seed in numpy's
    ValueError) are refused by the parser, echoing the number cut short."""
    from capsule_gym.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and len(err.splitlines()) == 1, err
    assert f"argument {option}: expected a" in err and len(err) < 200, err


def test_model_commands_take_a_config_with_an_env_section(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``modes --config`` (as ``--help`` lists its sections) takes a file with an ``env:``
    section, the one ``train`` and ``benchmark`` take: the vehicle override changes the
    modes exactly as the same override alone does, and a bad env field is still one line
    naming it."""
    from capsule_gym.cli import main

    vehicle = "vehicle:\n  carbody_mass_kg: 20000.0\n"
    both = tmp_path / "both.yaml"
    both.write_text("env:\n  actuator:\n    vertical_force_max_kN: 0.5\n" + vehicle)
    alone = tmp_path / "alone.yaml"
    alone.write_text(vehicle)
    got = []
    for args in (["--config", str(both)], ["--config", str(alone)], []):
        assert main(["modes", "--json", *args]) == 0
        got.append(json.loads(capsys.readouterr().out))
    assert got[0] == got[1] != got[2]
    bad = tmp_path / "bad.yaml"
    bad.write_text("env:\n  actuator:\n    bogus: 1\n")
    assert main(["modes", "--config", str(bad)]) == 2
    assert "env.actuator.bogus: unknown key" in capsys.readouterr().err
