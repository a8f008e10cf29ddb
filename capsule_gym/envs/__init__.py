"""The Gymnasium environments: CapsuleEDS-v1 as a single env and a native vector env.

Owns the env's arguments (:mod:`.settings`) and parameters (:mod:`.params`), the batched
engine that steps the physics core (:mod:`.engine`), the task: reward, limits and
termination (:mod:`.task`), what the vehicle measures (:mod:`.sensors`: the published
observation structure, scales, noise, kinematics, and the object controllers design
against), the single env (:mod:`.env`), the vector env (:mod:`.vector_env`), the
Stable-Baselines3 adapter (:mod:`.sb3`), the renderer (:mod:`.render`), the vehicle
variation drawn per episode (:mod:`.variation`) and the older env ids kept registered with
their defaults (:mod:`.versions`).

May import: :mod:`capsule_gym.physics`, gymnasium and the shared leaves (config, comfort,
ride_indices, io). Never controllers, training or studies.
"""
