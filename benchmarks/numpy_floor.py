"""How fast can a NumPy step of the LAMMPS-comparison piles be? The bare pipeline, timed.

``lammps_compare.py`` measures granular's whole step against LAMMPS. This script asks a
different question: how long do the *array operations the contact model needs* take by
themselves, with nothing of the engine around them (no contact objects, no law dispatch, no
ledger, no checks, no neighbour search: the candidate rows are taken from a settled engine
and frozen)? If that bare pipeline is already slower than LAMMPS' whole step, no arrangement
of the same NumPy operations can reach parity, and only compiled per-contact code could.

The bare step, for disks with a linear spring-dashpot, tangential spring and Coulomb cap, is
(R candidate rows, C touching, N bodies; dimers add the site rotation, the branch vectors and
the torques as cross products):

* candidates: gather both partners (complex positions; flat-wall rows project on the segment),
  difference, distance, select the touching rows                                    (R-sized);
* touching rows: normal, overlap, lever arms, relative velocity from four gathers, normal force,
  tangential spring update and Coulomb cap, force vector, torques, new contact memory  (C-sized);
* six ``np.bincount`` scatters (x, y, torque on both sides)                         (C-sized);
* velocity Verlet: two half kicks, one drift, accelerations from forces             (N-sized).

Its forces are checked against the engine's on the same state (they agree to rounding), so the
pipeline does the same work. Writes ``benchmarks/results/numpy_floor.json``: per N the bare
step, the engine's step on the same state (same process, alternating, CPU time) and, if
``results/lammps_compare.json`` has the same N, LAMMPS' step from there.

Run: ``python benchmarks/numpy_floor.py [--scenes disks,dimers] [--sizes 1000,16000,64000] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from granular.contact_laws.linear import coulomb_spring

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))


def bare_pipeline(sim):
    """A closure doing one bare step on copies of ``sim``'s state, rows and constants; and its forces.

    The rows and constants are read from the simulation's :class:`~granular.engine.numpy.NumpyEngine`
    (``sim.numpy_engine``), the engine this pipeline restates.
    """
    st = sim.state
    eng = sim.numpy_engine
    rows = eng.rows
    law = sim.law
    kn, gn, kt, gt, mu, dt = law.stiffness, law.damping, law.tangential_stiffness, law.tangential_damping, \
        law.friction, sim.dt
    nb = st.n_bodies
    NB = nb + len(eng.fast_links)
    I, Jz, BI, BJ = rows.I, rows.Jz, rows.BI, rows.BJ
    rsum, ri, meff = rows.rsum, rows.ri, rows.meff
    ng = rows.n_gather
    fA, fE, fEc = rows.fA, rows.fE, rows.fEc
    H = [rows.H.copy()]
    q, v = st.q.copy(), st.v.copy()
    inv, g = (x[:, :nb] for x in eng.inverse_mass())   # bodies only (the cache may include wall columns)
    a = [None]
    u = np.zeros(NB, np.complex128)
    om = np.zeros(NB)

    disks = eng.site_is_body
    sb = st.site_body
    off = st.site_offset[0] + 1j * st.site_offset[1]

    def forces():
        if disks:
            z = np.empty(nb, np.complex128)
            z.real = q[0]
            z.imag = q[1]
        else:                                          # sites of rigid bodies: X_b + e^{i theta_b} a_s
            zb = np.empty(nb, np.complex128)
            zb.real = q[0]
            zb.imag = q[1]
            rot = np.empty(nb, np.complex128)
            np.cos(q[2], out=rot.real)
            np.sin(q[2], out=rot.imag)
            z = rot[sb]
            z *= off
            z += zb[sb]
        zI = z[I]
        zJ = np.empty_like(zI)
        np.take(z, Jz, out=zJ[:ng], mode="clip")
        rel = zI[ng:] - fA
        rel *= fEc
        s = rel.real
        np.maximum(s, 0.0, out=s)
        np.minimum(s, 1.0, out=s)
        np.multiply(s, fE, out=zJ[ng:])
        zJ[ng:] += fA
        dz = zJ - zI
        dist = np.abs(dz)
        touch = (dist < rsum).nonzero()[0]
        d = dist[touch]
        n = dz[touch] * (1.0 / d)
        overlap = rsum[touch] - d
        bI, bJ = BI[touch], BJ[touch]
        li = ri[touch] - 0.5 * overlap
        u.real[:nb] = v[0]
        u.imag[:nb] = v[1]
        om[:nb] = v[2]
        oi, oj = om[bI], om[bJ]
        w = u[bI]
        w -= u[bJ]
        if disks:
            lj = d - li
            w *= n.conj()
            vn = w.real
            vt = w.imag + (oi * li + oj * lj)
        else:                                          # branch vectors from the body centres (static walls)
            zc = np.zeros(NB, np.complex128)
            zc[:nb] = zb
            pc = zI[touch] + li * n
            ai = pc - zc[bI]
            aj = pc - zc[bJ]
            w += 1j * (oi * ai - oj * aj)
            w *= n.conj()
            vn = w.real
            vt = w.imag
        me = meff[touch]
        fn = me * vn
        fn *= gn
        fn += kn * overlap
        ft, xi = coulomb_spring(H[0][0][touch], vt, dt, fn, kt, gt, me, mu)   # the law's own kernel
        newH = np.zeros_like(H[0])
        newH[0][touch] = xi
        H[0] = newH
        Fc = np.empty(touch.shape[0], np.complex128)
        np.negative(fn, out=Fc.real)
        Fc.imag = ft
        Fc *= n
        if disks:
            Ti = li * ft
            Tj = lj * ft
        else:
            Ti = (ai.conj() * Fc).imag
            Tj = -(aj.conj() * Fc).imag
        Fx, Fy = np.ascontiguousarray(Fc.real), np.ascontiguousarray(Fc.imag)
        F = np.empty((3, NB))
        np.subtract(np.bincount(bI, Fx, NB), np.bincount(bJ, Fx, NB), out=F[0])
        np.subtract(np.bincount(bI, Fy, NB), np.bincount(bJ, Fy, NB), out=F[1])
        np.add(np.bincount(bI, Ti, NB), np.bincount(bJ, Tj, NB), out=F[2])
        acc = F[:, :nb] * inv
        acc[:2] += g[:2]
        return acc, F

    def step():
        h = 0.5 * dt
        if a[0] is None:
            a[0] = forces()[0]
        v[...] += a[0] * h
        q[...] += v * dt
        a[0] = forces()[0]
        v[...] += a[0] * h

    return step, forces


def measure(scene: str, n: int, settle_steps: int, steps: int, rounds: int) -> dict:
    from lammps_scenes import GranularRunner, make_scene
    runner = GranularRunner(make_scene(scene, n))
    sim = runner.sim
    sim.engine = "numpy"              # the bare pipeline restates the numpy engine's step
    sim.block_rows = 10**9            # the bare pipeline is one block: compare like with like
    runner.run(settle_steps)
    step, forces = bare_pipeline(sim)
    # the bare forces are the engine's (same state, same memory)
    st = sim.state
    F_engine = sim.numpy_engine.current_forces(with_walls=True)   # (nothing advances; walls' columns too)
    F_bare = forces()[1]
    err = float(np.abs(F_bare - F_engine).max() / np.abs(F_engine).max())
    step, _ = bare_pipeline(sim)       # fresh copies: the check above advanced the bare memory
    bare, engine = [], []
    step()
    runner.run(2)
    for _ in range(rounds):
        t0 = time.process_time()
        for _ in range(steps):
            step()
        bare.append((time.process_time() - t0) / steps)
        t0 = time.process_time()
        runner.run(steps)
        engine.append((time.process_time() - t0) / steps)
    rows = sim.numpy_engine.rows
    return {"scene": scene, "n_sites": n, "candidate_rows": int(rows.I.shape[0]),
            "touching": int(sum(len(cs.contacts) for cs in sim.contacts())),
            "force_relative_difference_bare_vs_engine": err, "steps": steps, "rounds": rounds,
            "bare_seconds_per_step": bare, "engine_seconds_per_step": engine,
            "bare_best": min(bare), "engine_best": min(engine), "engine_over_bare": min(engine) / min(bare)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="1000,16000,64000")
    p.add_argument("--scenes", default="disks,dimers")
    p.add_argument("--quick", action="store_true", help="short settling and timing (smoke test)")
    p.add_argument("--out", default=str(HERE / "results" / "numpy_floor.json"))
    a = p.parse_args(argv)
    from lammps_scenes import DT, SETTLE_TIME
    lammps = {}
    ref = HERE / "results" / "lammps_compare.json"
    if ref.exists():
        for sc, block in json.loads(ref.read_text())["scenes"].items():
            for r in block.get("runs", []):
                if r.get("lammps"):
                    lammps[sc, r["n_sites"]] = 1.0 / r["lammps"]["steps_per_second_best"]
    import granular
    from granular.io import git_commit
    res = {"description": __doc__.split("\n")[0], "granular_version": granular.__version__,
           "git_commit": git_commit(), "numpy": np.__version__, "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
           "timing": "CPU time (process_time), best of alternating rounds, one process",
           "lammps_reference": str(ref.relative_to(HERE.parent)) if lammps else None, "runs": []}
    for sc, n in ((sc, int(s)) for sc in a.scenes.split(",") for s in a.sizes.split(",")):
        settle = int(SETTLE_TIME[sc] / DT[sc] * (0.1 if a.quick else 1.0))
        steps = max(20, int((2e5 if a.quick else 2e6) / n))
        rec = measure(sc, n, settle, steps, 3 if a.quick else 5)
        key = (sc, n)
        if key in lammps:
            rec["lammps_seconds_per_step"] = lammps[key]
            rec["bare_over_lammps"] = rec["bare_best"] / lammps[key]
            rec["best_ratio_any_numpy_arrangement"] = lammps[key] / rec["bare_best"]
        res["runs"].append(rec)
        print(f"{sc} N = {n}: bare {rec['bare_best'] * 1e6:.0f} us/step, engine {rec['engine_best'] * 1e6:.0f} us/step"
              + (f", LAMMPS {lammps[key] * 1e6:.0f} us/step: the bare pipeline alone reaches "
                 f"{rec['best_ratio_any_numpy_arrangement']:.2f} of LAMMPS" if key in lammps else "")
              + f" (forces agree to {rec['force_relative_difference_bare_vs_engine']:.1e})", flush=True)
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(res, indent=2))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
