"""The Stable-Baselines3 callbacks of a training run (:func:`~.training.train`).

:func:`training_callbacks` gives, in order: an atomic checkpoint every ``save_every`` calls
(:func:`~.checkpoints.save_checkpoint`, model last), an ``EvalCallback`` whose history
(``eval/evaluations.npz``) survives restarts and which records each evaluation's carbody
RMS, the stop at the next step once SIGINT or SIGTERM arrived, and, with ``log_every``, a
progress line every ``log_every`` steps (for a run whose output goes to a file).
"""

from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .checkpoints import save_checkpoint


def training_callbacks(ckpt_dir: Path, save_every: int, vecnorm: Any, eval_env: Any,
                       eval_dir: Path, keep_evals_until: int, n_eval_episodes: int,
                       eval_every: int, stop: dict[str, Any], log_every: int = 0) -> list[Any]:
    """The callbacks of a run writing checkpoints to ``ckpt_dir`` (every ``save_every``
    calls, with ``vecnorm``, or None) and evaluations on ``eval_env`` to ``eval_dir`` (every
    ``eval_every`` calls, ``n_eval_episodes`` each; the history up to ``keep_evals_until``
    steps kept, -1: none). ``stop``: ``signum`` (None until a signal arrived) and ``saved``
    (the last checkpoint's steps, what a second signal keeps), shared with the signal
    handler; ``log_every``: steps between progress lines (0: none)."""
    import time

    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    last: dict[str, Any] = {"rms": None}  # the last evaluation's carbody RMS (mm/s^2)

    def say(msg: str) -> None:
        print(f"train: {msg}", flush=True)

    class AtomicCheckpoint(BaseCallback):
        """SB3's CheckpointCallback, with every file written atomically (model last)."""

        def _on_step(self) -> bool:
            if self.n_calls % save_every == 0:
                save_checkpoint(self.model, ckpt_dir, vecnorm)
                stop["saved"] = int(self.model.num_timesteps)  # what a second signal keeps
            return True

    class MergingEval(EvalCallback):
        """EvalCallback whose history (``evaluations.npz``) survives restarts: entries up
        to the resumed checkpoint are kept, and the file is replaced atomically."""

        def __init__(self) -> None:
            super().__init__(eval_env, n_eval_episodes=n_eval_episodes, eval_freq=eval_every,
                             best_model_save_path=None, log_path=str(eval_dir),
                             deterministic=True, verbose=0)
            self.final = eval_dir / "evaluations.npz"
            self.log_path = str(eval_dir / ".evaluations.tmp")  # np.savez adds .npz
            if self.final.is_file():
                try:
                    with np.load(self.final) as old:
                        t, r, n = old["timesteps"], old["results"], old["ep_lengths"]
                except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
                    print(f"train: {self.final} was corrupt; evaluation history restarts",
                          file=sys.stderr)
                    return
                keep = t <= keep_evals_until
                if keep.any() and r.shape[1] != n_eval_episodes:
                    print(f"train: {self.final} has {r.shape[1]} episodes per evaluation, "
                          f"not {n_eval_episodes}; evaluation history restarts",
                          file=sys.stderr)
                    return
                self.evaluations_timesteps = [int(x) for x in t[keep]]
                self.evaluations_results = [list(map(float, x)) for x in r[keep]]
                self.evaluations_length = [list(map(int, x)) for x in n[keep]]

        def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]
                                  ) -> None:
            super()._log_success_callback(locals_, globals_)
            info = locals_.get("info") or {}
            if locals_.get("done") and "rms_acc_vertical" in info:  # the episode's RMS
                self._rms.append((float(info["rms_acc_vertical"]),
                                  float(info["rms_acc_lateral"])))

        def _on_step(self) -> bool:
            self._rms: list[tuple[float, float]] = []
            ok = super()._on_step()
            tmp = Path(f"{self.log_path}.npz")
            if tmp.is_file():
                os.replace(tmp, self.final)
                if self._rms:
                    v, lat = (1e3 * float(np.mean(x)) for x in zip(*self._rms, strict=True))
                    last["rms"] = (v, lat)
                    if log_every:
                        say(f"evaluation at {self.num_timesteps:,} steps: mean reward "
                            f"{self.last_mean_reward:.1f}, carbody RMS vertical / lateral "
                            f"{v:.3f} / {lat:.3f} mm/s^2 ({len(self._rms)} episodes)")
            return ok

    class StopOnSignal(BaseCallback):
        """Ends ``learn`` at the next step once SIGINT or SIGTERM arrived."""

        def _on_step(self) -> bool:
            return stop["signum"] is None

    class ProgressLog(BaseCallback):
        """A line every ``log_every`` steps: steps done, steps per second since the last
        line, the last evaluation's carbody RMS (for a run whose output goes to a file)."""

        def _on_training_start(self) -> None:
            self._t, self._n = time.perf_counter(), int(self.num_timesteps)
            self._next = (self._n // log_every + 1) * log_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                now = time.perf_counter()
                fps = (self.num_timesteps - self._n) / max(now - self._t, 1e-9)
                rms = last["rms"]
                say(f"{self.num_timesteps:,} steps, {fps:,.0f} steps/s, last evaluation's "
                    "carbody RMS vertical / lateral "
                    + ("(none yet)" if rms is None else f"{rms[0]:.3f} / {rms[1]:.3f} mm/s^2"))
                self._t, self._n = now, int(self.num_timesteps)
                self._next = (self.num_timesteps // log_every + 1) * log_every
            return True

    return [AtomicCheckpoint(), MergingEval(), StopOnSignal(),
            *([ProgressLog()] if log_every else [])]
