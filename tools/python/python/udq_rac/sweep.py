"""`python -m udq_rac.sweep`: the sweep of `rac sweep` on a Ray cluster (`--ray ADDRESS`) or
on this machine; `udq_rac.sweep` the function is the same from Python (`udq_rac._sweep`
has both and says how they work)."""

import sys

from udq_rac._sweep import main

if __name__ == "__main__":
    sys.exit(main())
