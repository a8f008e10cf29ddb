"""Studies: what the project measures with the layers below.

Owns passive runs and their summaries (:mod:`.simulate`), the paper's tables
(:mod:`.reference`), the claim checks and the reproduction report (:mod:`.claims`,
:mod:`.reproduce`), the passive-versus-active benchmark (:mod:`.benchmark`), one policy
scored with the benchmark's metrics (:mod:`.policy_eval`) and sweeps and hyperparameter
search (:mod:`.sweep`).

May import every layer below (control, envs, physics) and the shared leaves; nothing
imports a study except the command line.
"""
