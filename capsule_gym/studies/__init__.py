"""Studies: what the project measures with the layers below.

Owns passive runs and their summaries (:mod:`.simulate`), the paper's tables
(:mod:`.reference`), the claim checks (verdict machinery :mod:`.verdicts`, signal
metrics :mod:`.signals`, how the paper's words are read :mod:`.readings`, the claims
:mod:`.claims`), the reasons for the misses
(:mod:`.diagnosis`), the reproduction report (:mod:`.reproduce`, its figures
:mod:`.figures`, explanations :mod:`.explained` and tables :mod:`.markdown`), the
passive-versus-active benchmark (:mod:`.benchmark`, what it runs
:mod:`.benchmark_spec`, its report :mod:`.benchmark_report`, its statistics
:mod:`.benchmark_stats`, verdicts :mod:`.benchmark_verdicts` and charts
:mod:`.benchmark_plots`), one policy scored with the
benchmark's metrics (:mod:`.policy_eval`), sweeps and hyperparameter search
(:mod:`.sweep`), and the nominal designs on vehicles that differ: closed-loop stability
and the robustness table (:mod:`.robustness`).

May import every layer below (control, envs, physics) and the shared leaves; nothing
imports a study except the command line.
"""
