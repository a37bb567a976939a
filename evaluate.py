"""Roll out trained policies: `python evaluate.py --help` (the logic lives in `vihateleop_policy.evaluation`)."""

import sys

from vihateleop_policy.evaluation import main

if __name__ == "__main__":
    sys.exit(main())
