"""The command line's conventions (issue 24): --version, defaults and choices in every help,
one spelling per option, a quiet closed pipe and Ctrl-C, the benchmark's units and signs."""

from __future__ import annotations

import argparse
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from capsule_gym import cli

ROOT = Path(__file__).resolve().parents[2]


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    p = cli.build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_version_is_the_package_metadata() -> None:
    import tomllib

    want = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    r = subprocess.run([sys.executable, "-m", "capsule_gym", "--version"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"capsule-gym {want} (environment " \
        "CapsuleEDS-v1)"
    import capsule_gym

    assert capsule_gym.__version__ == want


def test_every_option_has_help_and_shows_its_default() -> None:
    for name, sp in _subcommands().items():
        text = sp.format_help()
        for a in sp._actions:
            if a.help == argparse.SUPPRESS or isinstance(a, argparse._HelpAction):
                continue
            assert a.help, f"{name} {a.option_strings}: no help text"
            if a.default not in (None, False) and not a.required:
                # argparse's ArgumentDefaultsHelpFormatter appends it; checked in the text
                assert f"(default: {a.default})" in " ".join(text.split()), (name, a.dest)
            if a.choices:
                assert all(str(c) in text for c in a.choices), (name, a.dest)


def test_one_spelling_per_option_across_commands() -> None:
    """Each destination has one visible option string, and each option string one
    destination, across all commands (``--policy`` is one path in evaluate and NAME=PATH
    entries in benchmark: two destinations, documented)."""
    by_dest: dict[str, set[str]] = {}
    by_opt: dict[str, set[str]] = {}
    for sp in _subcommands().values():
        for a in sp._actions:
            if a.help == argparse.SUPPRESS or not a.option_strings or a.dest == "help":
                continue
            by_dest.setdefault(a.dest, set()).update(a.option_strings)
            for o in a.option_strings:
                by_opt.setdefault(o, set()).add(a.dest)
    assert {d: o for d, o in by_dest.items() if len(o) > 1} == {}
    assert {o: d for o, d in by_opt.items() if len(d) > 1 and o != "--policy"} == {}
    assert "--speeds-kmh" in by_opt and "--speed-kmh" in by_opt and "--episodes" in by_opt


def test_deprecated_spellings_still_work_and_say_so(capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    args = cli.build_parser().parse_args(["benchmark", "--speeds", "600", "--seeds", "3"])
    assert args.speeds == "600" and args.episodes == 3
    err = capsys.readouterr().err
    assert "--speeds is deprecated; use --speeds-kmh" in err
    assert "--seeds is deprecated; use --episodes" in err


def test_config_wherever_an_env_is_built() -> None:
    cmds = _subcommands()
    for name in ("equilibrium", "modes", "simulate", "reproduce", "benchmark", "evaluate",
                 "train"):
        assert any("--config" in a.option_strings for a in cmds[name]._actions), name


def test_constants_kept_here_match_their_sources() -> None:
    from capsule_gym.physics.params import DESIGNS
    from capsule_gym.studies.benchmark_spec import (
        CONTROLLERS,
        DEFAULT_CONTROLLERS,
        DEFAULT_SCENARIOS,
        PRIVILEGED,
        SCENARIOS,
        VARIATION_TUNED,
    )

    assert cli.DESIGNS == DESIGNS
    assert cli.BENCHMARK_CONTROLLERS == CONTROLLERS, \
        "a benchmark controller was added: add it to capsule_gym.cli.BENCHMARK_CONTROLLERS"
    assert cli.BENCHMARK_DEFAULT_CONTROLLERS == DEFAULT_CONTROLLERS
    assert cli.BENCHMARK_VARIATION_TUNED == VARIATION_TUNED
    assert cli.BENCHMARK_PRIVILEGED == PRIVILEGED
    from capsule_gym.studies.benchmark_spec import OPT_IN

    assert cli.BENCHMARK_OPT_IN == OPT_IN
    assert cli.BENCHMARK_SCENARIOS == tuple(SCENARIOS)
    assert cli.BENCHMARK_DEFAULT_SCENARIOS == DEFAULT_SCENARIOS


def test_closed_pipe_ends_quietly() -> None:
    """The reader is gone before the command writes (``capsule-gym modes | head -c 0``):
    no traceback, status 141 (128 + SIGPIPE), as a shell tool."""
    p = subprocess.Popen([sys.executable, "-m", "capsule_gym", "modes"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_ctrl_c_is_one_line(monkeypatch: pytest.MonkeyPatch,
                            capsys: pytest.CaptureFixture[str]) -> None:
    def interrupted(args: argparse.Namespace) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_forces", interrupted)
    assert cli.main(["forces"]) == 130
    assert capsys.readouterr().err.strip() == "capsule-gym forces: interrupted"


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_of_a_benchmark_has_no_traceback(jobs: str, tmp_path: Path) -> None:
    """Ctrl-C as a terminal sends it: SIGINT to the whole process group (the spawned
    workers too), once the run is under way."""
    import os
    import selectors
    import time

    def as_from_a_terminal() -> None:
        # a shell starts a command with SIGINT at its default and unblocked; a pytest worker
        # may have inherited it ignored or blocked, and a child inherits both
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    p = subprocess.Popen([sys.executable, "-m", "capsule_gym", "benchmark", "--designs", "A,B,C",
                          "--episodes", "2", "--jobs", jobs, "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                         preexec_fn=as_from_a_terminal)
    # past the imports, the core's compilation (a fresh clone has no numba cache) and the
    # policies' check, into the cells: the progress bar names its first cell
    assert p.stderr is not None
    sel = selectors.DefaultSelector()
    sel.register(p.stderr, selectors.EVENT_READ)
    head, deadline = b"", time.monotonic() + 400
    while b"km/h]" not in head and time.monotonic() < deadline and p.poll() is None:
        if sel.select(timeout=1.0):
            head += os.read(p.stderr.fileno(), 65536)
    sel.close()
    assert b"km/h]" in head, head.decode()[-2000:]
    os.killpg(p.pid, signal.SIGINT)
    _, rest = p.communicate(timeout=120)
    err = (head + rest).decode()
    assert "Traceback" not in err, err[-2000:]
    assert p.returncode == 130, err[-2000:]


# ------------------------------------------------------------------ benchmark output format

def _metrics(rms_v: float, rms_l: float) -> object:
    from capsule_gym.control.evaluate import EpisodeMetrics

    return EpisodeMetrics(seed=1, speed_kmh=600.0, steps=10, terminated=False,
                          termination_reason="", rms_acc_vertical=rms_v, rms_acc_lateral=rms_l,
                          iso_acc_vertical=rms_v / 2, iso_acc_lateral=rms_l / 2,
                          sperling_vertical=1.5, sperling_lateral=1.2, peak_force_kN=0.2,
                          stroke_use=0.3, episode_reward=5.0)


def test_csv_columns_carry_units_and_values_in_them(tmp_path: Path) -> None:
    import csv

    from capsule_gym.studies.benchmark import write_csv
    from capsule_gym.studies.benchmark_spec import Row

    write_csv([Row("lqr", "A", 600.0, _metrics(0.002, 0.0005))], tmp_path / "b.csv")  # type: ignore[arg-type]
    (row,) = csv.DictReader((tmp_path / "b.csv").open())
    assert float(row["rms_vertical_mm_s2"]) == pytest.approx(2.0)  # 0.002 m/s^2
    assert float(row["rms_lateral_mm_s2"]) == pytest.approx(0.5)
    assert float(row["iso_wk_vertical_mm_s2"]) == pytest.approx(1.0)
    assert float(row["peak_force_kN"]) == pytest.approx(0.2)
    for col in row:  # every measured column names its unit (or is a count / label / ratio)
        assert col in ("scenario", "controller", "information_class", "learned",
                       "policy_run", "design", "seed", "terminated",
                       "termination_reason", "episode_reward", "steps") or any(
            col.endswith(u) for u in ("_mm_s2", "_kmh", "_kN", "_of_limit")) \
            or col.startswith("sperling_wz"), col


def test_reduction_is_printed_as_a_negative_change() -> None:
    from capsule_gym.studies.benchmark_report import _table_lines, summarize
    from capsule_gym.studies.benchmark_spec import Row, controller_label

    rows = [Row(c, "A", 600.0, _metrics(v, v / 2)) for c, v in  # type: ignore[arg-type]
            (("passive", 0.004), ("passive", 0.004), ("lqr", 0.0004), ("lqr", 0.0004),
             ("skyhook", 0.005), ("skyhook", 0.005))]
    lines = _table_lines(summarize(rows))
    assert "RMS change vs passive" in lines[0]
    lqr = next(line for line in lines if line.startswith(f"| {controller_label('lqr')} |"))
    sky = next(line for line in lines if line.startswith("| skyhook |"))
    assert "| -90 % / -90 % |" in lqr  # a tenth of passive
    assert "| +25 % / +25 % |" in sky  # worse than passive


def test_summary_json_is_in_the_csv_units() -> None:
    from capsule_gym.studies.benchmark_report import summarize, summary_json
    from capsule_gym.studies.benchmark_spec import Row

    rows = [Row(c, "A", 600.0, _metrics(v, v)) for c, v in  # type: ignore[arg-type]
            (("passive", 0.004), ("passive", 0.002), ("lqr", 0.001), ("lqr", 0.001))]
    js = summary_json({"paper": summarize(rows)}, [1, 2], 2.0, True, 1.0, 1)
    lqr = next(e for e in js["scenarios"]["paper"] if e["controller"] == "lqr")
    assert lqr["rms_vertical_mm_s2"]["mean"] == pytest.approx(1.0)
    assert lqr["rms_change_vs_passive"]["vertical"] == pytest.approx(1.0 / 3.0 - 1.0)
    passive = next(e for e in js["scenarios"]["paper"] if e["controller"] == "passive")
    # Student t, 2 samples: t(0.975, 1) * s / sqrt(2), s = sqrt(2) mm/s^2
    assert passive["rms_vertical_mm_s2"]["ci95"] == pytest.approx(12.7062047 * 1.0, rel=1e-6)
    assert not math.isnan(passive["rms_vertical_mm_s2"]["mean"])
