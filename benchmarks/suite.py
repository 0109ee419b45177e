"""Run time against error over the scene suite: a thin wrapper of ``flecsph bench``.

    python benchmarks/suite.py --quick                 # = flecsph bench --quick
    python benchmarks/suite.py --scene sod1d_test1 --out benchmarks/results/suite

The suite itself (scenes, grids, measurements, Pareto fronts) is
``flecsph.drivers.bench``, importable from the installed package.
"""

import sys

from flecsph.drivers.bench import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
