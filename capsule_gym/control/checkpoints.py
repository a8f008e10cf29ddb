"""Training checkpoints: written atomically, found again after an interruption.

A checkpoint of ``folder`` is ``model_<steps>_steps.zip`` (SB3's model) with, when the run
has them, ``model_vecnormalize_<steps>_steps.pkl`` and ``model_replay_buffer_<steps>_steps.pkl``.
Every file is written atomically and the model last, so that a checkpoint whose model file
exists is complete; :func:`find_resume_checkpoint` takes the newest complete one and skips
(and names) corrupt ones.
"""

from __future__ import annotations

import io
import pickle
import re
import sys
import zipfile
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..io import _write_with, write_bytes


class _KeepOpen(io.BytesIO):
    """A buffer SB3's ``save`` may "close" (it closes what it opens) without losing it."""

    def close(self) -> None:
        return None


def model_bytes(model: Any) -> bytes:
    buf = _KeepOpen()
    model.save(buf)
    return buf.getvalue()


def pickle_to(path: Path, obj: Any) -> None:
    """``obj`` pickled into ``path`` atomically (what SB3's VecNormalize.save and
    save_replay_buffer write, through a temporary file and a rename)."""
    _write_with(path, lambda fh: pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL))


def save_checkpoint(model: Any, folder: Path, vecnorm: Any = None) -> Path:
    """Save ``model`` (and its VecNormalize, and its replay buffer if it has one) as the
    checkpoint ``model_<steps>_steps.zip`` of ``folder``; every file atomically, the model
    last, so that a checkpoint whose model file exists is complete."""
    steps = int(model.num_timesteps)
    folder.mkdir(parents=True, exist_ok=True)
    if getattr(model, "replay_buffer", None) is not None:
        pickle_to(folder / f"model_replay_buffer_{steps}_steps.pkl", model.replay_buffer)
    if vecnorm is not None:
        pickle_to(folder / f"model_vecnormalize_{steps}_steps.pkl", vecnorm)
    path = folder / f"model_{steps}_steps.zip"
    write_bytes(path, model_bytes(model))
    return path


def zip_ok(path: Path) -> str | None:
    """None for a readable SB3 zip; else what is wrong with it."""
    if path.stat().st_size == 0:
        return "empty"
    try:
        with zipfile.ZipFile(path) as zf:
            if zf.testzip() is not None:
                return "bad CRC"
            if "data" not in zf.namelist():
                return "truncated or not an SB3 model"
    except (zipfile.BadZipFile, OSError, EOFError):
        return "truncated or not a zip file"
    return None


def _pickle_ok(path: Path) -> str | None:
    try:
        with path.open("rb") as fh:
            pickle.load(fh)  # noqa: S301 (the run's own checkpoint)
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, OSError):
        return "truncated or corrupt"
    return None


def find_resume_checkpoint(folder: Path, normalize: bool) -> tuple[int, Path] | None:
    """The newest complete checkpoint of ``folder`` (None if there is none).

    Checkpoints whose model zip (or VecNormalize pickle) is empty, truncated or corrupt are
    skipped and named in one line on stderr. A checkpoint whose VecNormalize statistics are
    missing altogether is refused (:class:`ConfigError`): resuming would restart them.
    """
    found = []
    for p in folder.glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    skipped = []
    chosen = None
    for steps, p in sorted(found, reverse=True):
        why = zip_ok(p)
        vn = folder / f"model_vecnormalize_{steps}_steps.pkl"
        if why is None and normalize:
            if not vn.is_file():
                raise ConfigError(
                    f"resume: {p.name} has no normalisation statistics ({vn.name} is "
                    "missing); resuming would restart them: delete the checkpoint to resume "
                    "from an older one, or train into a new --out")
            why = _pickle_ok(vn)
            if why is not None:
                why = f"{vn.name} {why}"
        if why is None:
            chosen = (steps, p)
            break
        skipped.append(f"{p.name} ({why})")
    if skipped:
        print("train: skipped corrupt checkpoints: " + ", ".join(skipped), file=sys.stderr)
    return chosen
