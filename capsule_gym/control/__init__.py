"""Controllers and how they are made: classical controllers, trained policies, training.

Owns the table of every controller, classical or learned (:mod:`.registry`: name -> class,
observation, gains, whether learned), the classical controllers and their gains
(:mod:`.controllers`: passive, LQR, preview LQR; :mod:`.skyhook`), the one place that makes
any of them by name (:mod:`.factory`), trained policies (:mod:`.policy_format`: the safe
file format and its checks; :mod:`.policy_env`: what a policy was trained on and its checks
against the env; :mod:`.sb3_zip`: a bare SB3 zip read without unpickling;
:mod:`.sb3_export`: SB3 models to the safe format, and the fine-tuning start;
:mod:`.policy`: running one, the controller wrapper), residual policies on the LQR
(:mod:`.residual`, and their SB3 wrapper :mod:`.residual_sb3`), Stable-Baselines3 training
(:mod:`.training`, the loop; its callbacks :mod:`.callbacks`; the selection of the policy
to ship :mod:`.selection`; the names of its algorithms :mod:`.algorithms`, its
hyperparameter files :mod:`.hyperparams` and checkpoints :mod:`.checkpoints`; the
regularised TD3 of :mod:`.td3`), the episode metrics that evaluate any controller
(:mod:`.evaluate`), and output feedback from the vehicle's sensors: the Kalman filter
(:mod:`.estimation`) and the LQG controllers on it (:mod:`.lqg`, the known-vehicle LQG
among them), the privileged channel by which a reference controller is told each vehicle's
draw (:mod:`.privileged`), model predictive control under the limits on the LQG's filter
(:mod:`.mpc`), and the adaptive LQG, a learned identifier of the vehicle
(:mod:`.identifier`) that schedules the LQG designed on it (:mod:`.adaptive`), and its
training recipe (:mod:`.adaptive_training`).

May import: :mod:`capsule_gym.envs`, :mod:`capsule_gym.physics` and the shared leaves.
Never studies.
"""
