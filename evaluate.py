"""Roll out trained policies for 100-episode benchmarks (the evaluation issue builds it)."""

import sys

if __name__ == "__main__":
    sys.exit("evaluate.py: the rollout benchmark is not implemented yet; see the project's open issues.")
