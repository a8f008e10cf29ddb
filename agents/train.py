"""Train a ride-comfort controller: ``python agents/train.py --algo sac --design A``.

The same as ``capsule-gym train``; hyperparameters in ``configs/agents/<algo>.yml``
(rl_zoo3 format). Interrupt with Ctrl-C and run the same command again to resume.
"""

import sys

from capsule_gym.cli import main

if __name__ == "__main__":
    sys.argv = [sys.argv[0], "train", *sys.argv[1:]]
    sys.exit(main(sys.argv[1:]))
