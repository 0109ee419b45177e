"""Run a scene for a number of steps with the distributed hydro driver (or, with
--serial, the serial one) and save the final fields, ordered by particle id.

    mpiexec -n 4 python _hydro_ranks.py SCENE.par STEPS OUT.npz [KEY=VALUE ...]
    python _hydro_ranks.py --serial SCENE.par STEPS OUT.npz [KEY=VALUE ...]

Rank 0 writes OUT.npz with the fields, the times, the per-step dt and the
scalar rows (mass, energies, momenta) of every step.
"""

import sys

import numpy as np

from flecsph.core.comm import world
from flecsph.core.config import load_config
from flecsph.drivers.distributed import (DistributedHydroGravitySimulation, DistributedHydroSimulation,
                                         gather_by_id, share_of)
from flecsph.drivers.hydro import HydroSimulation, initial_particles
from flecsph.drivers.hydro_gravity import HydroGravitySimulation

FIELDS = ("x", "v", "a", "u", "rho", "h", "P", "c", "m")


def main(argv):
    serial = argv[0] == "--serial"
    if serial:
        argv = argv[1:]
    path, steps, out = argv[0], int(argv[1]), argv[2]
    cfg = load_config(path, overrides=argv[3:])
    particles, box = initial_particles(cfg)
    comm = world()
    gravity = cfg.driver is not None and cfg.driver.kind == "hydro_gravity"
    if serial:
        sim = (HydroGravitySimulation if gravity else HydroSimulation)(cfg, particles, box=box)
    else:
        cls = DistributedHydroGravitySimulation if gravity else DistributedHydroSimulation
        sim = cls(cfg, share_of(particles, comm.rank, comm.size), box=box, comm=comm)
    try:
        sim.initialise()
        rows, dts = [sim.scalar_quantities()], []
        for _ in range(steps):
            dt = sim.next_dt([cfg.time.final_time])
            sim.advance(dt)
            dts.append(dt)
            rows.append(sim.scalar_quantities())
    except Exception as exc:  # one rank's failure ends all of them, with its message
        print(f"rank {comm.rank}: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        comm.abort(3)
        raise
    arrays = {name: np.asarray(sim.p.fields[name]) for name in FIELDS}
    arrays["id"] = np.asarray(sim.p.id)
    merged = gather_by_id(comm, arrays)
    if comm.rank == 0:
        keys = list(rows[0])
        np.savez(out, t=sim.t, dts=np.array(dts), ranks=comm.size,
                 scalars=np.array([[r[k] for k in keys] for r in rows]), scalar_names=np.array(keys),
                 halo=getattr(sim, "halo_received", 0), **merged)


if __name__ == "__main__":
    main(sys.argv[1:])
