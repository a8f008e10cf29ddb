"""The capsule's physics: the equivalent EDS model and the 15-DOF vehicle on the guideway.

Owns the compiled right-hand side and RK4 integrator (:mod:`.core`, the only hot loop) and
the thread pool it spreads a batch over (:mod:`.pool`), the EDS force law (:mod:`.eds`),
the parameter dataclasses (:mod:`.params`), equilibrium, lift-off and the core's parameter
rows (:mod:`.model`), the guideway irregularity (:mod:`.guideway`), the linearisation and
modes (:mod:`.linear`), the vehicle batch and its slot factory (:mod:`.fleet`) and the
state's names and sizes (:mod:`.layout`).

May import: numpy, scipy, numba and the shared leaves :mod:`capsule_gym.config`,
:mod:`capsule_gym.comfort` and :mod:`capsule_gym.io`. Nothing here knows about
environments, controllers or studies.
"""
