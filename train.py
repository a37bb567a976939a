"""Train a visual-tactile diffusion policy on a LeRobot dataset (the policy issue builds it)."""

import sys

if __name__ == "__main__":
    sys.exit("train.py: the policy (vihateleop_policy) is not implemented yet; see the project's open issues.")
