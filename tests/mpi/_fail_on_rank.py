"""flecsph run with a fault injected on one rank: rank R raises at step S.

    mpiexec -n 2 python _fail_on_rank.py R S FILE [flecsph run options ...]
"""

import sys

from flecsph.drivers import distributed
from flecsph.drivers.cli import main

RANK, STEP = int(sys.argv[1]), int(sys.argv[2])
_advance = distributed.DistributedHydroSimulation.advance


def advance(self, dt):
    if self.comm.rank == RANK and self.step == STEP:
        raise distributed.RunFailure(f"step {self.step}: injected fault on rank {RANK}")
    return _advance(self, dt)


distributed.DistributedHydroSimulation.advance = advance
sys.exit(main(["run", *sys.argv[3:]]))
