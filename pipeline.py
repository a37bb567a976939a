"""The main job: `python pipeline.py --help` (the logic lives in `vihateleop_policy.pipeline`)."""

import sys

from vihateleop_policy.pipeline import main

if __name__ == "__main__":
    sys.exit(main())
