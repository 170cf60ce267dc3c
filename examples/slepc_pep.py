#!/usr/bin/python3
"""Damped modes of a grainwave block with SLEPc's PEP solver, under MPI.

The block's matrices come from `grainwave export --format petsc --petsc-scalar complex --out DIR`.
The QEP is (lambda^2 M + lambda D + K) U = 0 with lambda = j w (w = -j lambda, Im w > 0 decay),
non-dimensional (R = m = kn = 1). This script solves it with TOAR and shift-and-invert at
lambda0 = j w0 (the target frequency w0), prints the frequencies w nearest w0, their backward
errors computed here from M, D, K, and the timings.

    grainwave export --lattice fcc --cells 6 --boundary periodic --zeta 0.05 --rk 1 --rd 0.5 \
        --format petsc --petsc-scalar complex --out output/fcc6
    mpirun --allow-run-as-root -np 2 /usr/bin/python3 examples/slepc_pep.py output/fcc6 \
        --target 1 --nev 20

Needs petsc4py and slepc4py built with complex scalars (Debian: python3-petsc4py-complex3.18,
python3-slepc4py-complex3.18, openmpi-bin; use Debian's /usr/bin/python3). With several MPI
ranks the LU factorisation of Q(lambda0) must be parallel: MUMPS (Debian's complex PETSc has
it). Extra PETSc/SLEPc options (-pep_*, -st_*, -ksp_*, -pc_*) on the command line override
the defaults set here, e.g. -pep_view or -pc_factor_mat_solver_type superlu_dist.
"""

import argparse
import glob
import json
import os
import sys
import time


def pick_complex_petsc():
    """Debian installs real and complex builds side by side, each with its own petsc4py and
    slepc4py under $PETSC_DIR/lib/python3/dist-packages (its .pth files read PETSC_DIR and
    SLEPC_DIR when Python starts). Prefer the complex builds unless the caller chose."""
    for var, pattern in (
        ("PETSC_DIR", "/usr/lib/petscdir/petsc*/*-complex"),
        ("SLEPC_DIR", "/usr/lib/slepcdir/slepc*/*-complex"),
    ):
        if var not in os.environ:
            c = sorted(glob.glob(pattern))
            if c:
                os.environ[var] = c[-1]
        if var in os.environ:
            d = os.path.join(os.environ[var], "lib", "python3", "dist-packages")
            if os.path.isdir(d) and d not in sys.path:
                sys.path.insert(0, d)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", help="folder written by grainwave export (M.petsc, D.petsc, K.petsc)")
    ap.add_argument("--target", type=float, required=True, help="target frequency w0")
    ap.add_argument("--nev", type=int, default=20, help="number of modes nearest the target")
    ap.add_argument("--ncv", type=int, default=0, help="subspace size (0: SLEPc's default)")
    ap.add_argument("--tol", type=float, default=1e-10, help="relative tolerance of TOAR")
    ap.add_argument("--max-it", type=int, default=1000)
    ap.add_argument("--csv", help="write index,re_omega,im_omega,backward_error here (rank 0)")
    ap.add_argument(
        "--compare",
        help="a `grainwave modes` CSV of the same block and target: report the largest "
        "relative difference of the frequencies",
    )
    args, petsc_args = ap.parse_known_args()
    if args.nev < 1:
        ap.error("--nev: must be at least 1")

    pick_complex_petsc()
    import petsc4py

    petsc4py.init([sys.argv[0]] + petsc_args)
    import slepc4py

    slepc4py.init([sys.argv[0]] + petsc_args)
    from petsc4py import PETSc
    from slepc4py import SLEPc
    import numpy as np

    comm = PETSc.COMM_WORLD
    rank, size = comm.getRank(), comm.getSize()

    def say(*a):
        if rank == 0:
            print(*a, flush=True)

    with open(os.path.join(args.dir, "block.json")) as f:
        meta = json.load(f)
    complex_build = np.dtype(PETSc.ScalarType).kind == "c"
    if not complex_build:
        sys.exit(
            "error: this PETSc has real scalars; the target lambda0 = j w0 is complex. Install "
            "python3-petsc4py-complex3.18 python3-slepc4py-complex3.18 (or set PETSC_DIR and "
            "SLEPC_DIR to complex builds)"
        )
    if meta.get("petsc_scalar") != "complex":
        sys.exit(
            "error: %s was exported for %s PETSc; rerun grainwave export with "
            "--petsc-scalar complex" % (args.dir, meta.get("petsc_scalar"))
        )

    t0 = time.perf_counter()
    mats = []
    for name in ("K", "D", "M"):
        v = PETSc.Viewer().createBinary(os.path.join(args.dir, name + ".petsc"), "r", comm=comm)
        a = PETSc.Mat().create(comm=comm)
        a.setType(PETSc.Mat.Type.AIJ)
        a.load(v)
        v.destroy()
        mats.append(a)
    K, D, M = mats
    t_load = time.perf_counter() - t0
    n = K.getSize()[0]
    say(
        "block: %s %s, %s boundary, %d DOF; %d MPI ranks; loaded in %.3f s"
        % (meta.get("lattice"), meta.get("cells"), meta.get("boundary"), n, size, t_load)
    )

    has = getattr(PETSc.Sys, "hasExternalPackage", None)
    mumps = bool(has and has("mumps"))
    if size > 1 and not mumps:
        sys.exit(
            "error: %d ranks need a parallel LU (MUMPS), and this PETSc has none; run on one "
            "rank or install a PETSc with MUMPS" % size
        )

    pep = SLEPc.PEP().create(comm=comm)
    pep.setOperators([K, D, M])
    pep.setProblemType(SLEPc.PEP.ProblemType.GENERAL)
    pep.setType(SLEPc.PEP.Type.TOAR)
    lam0 = 1j * args.target
    pep.setTarget(lam0)
    pep.setWhichEigenpairs(SLEPc.PEP.Which.TARGET_MAGNITUDE)
    if args.ncv > 0:
        pep.setDimensions(args.nev, args.ncv)
    else:
        pep.setDimensions(args.nev)
    pep.setTolerances(args.tol, args.max_it)
    st = pep.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.LU)
    solver = "mumps" if mumps else "petsc"
    pc.setFactorSolverType(solver)
    pep.setFromOptions()
    say(
        "PEP: %s, shift-and-invert at lambda0 = %sj (w0 = %g), LU by %s, nev %d, tol %g"
        % (pep.getType(), args.target, args.target, pc.getFactorSolverType(), args.nev, args.tol)
    )

    t0 = time.perf_counter()
    pep.setUp()
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    pep.solve()
    t_solve = time.perf_counter() - t0
    nconv = pep.getConverged()
    its = pep.getIterationNumber()

    fro = PETSc.NormType.FROBENIUS
    nm, nd, nk = M.norm(fro), D.norm(fro), K.norm(fro)
    x = K.createVecs("right")
    r, t = x.duplicate(), x.duplicate()
    rows = []
    for i in range(nconv):
        lam = pep.getEigenpair(i, x)
        # r = (lam^2 M + lam D + K) x
        K.mult(x, r)
        D.mult(x, t)
        r.axpy(lam, t)
        M.mult(x, t)
        r.axpy(lam * lam, t)
        a = abs(lam)
        be = r.norm() / ((a * a * nm + a * nd + nk) * x.norm())
        w = -1j * lam
        rows.append((w, be))
    rows.sort(key=lambda p: abs(p[0] - args.target))

    say("converged %d (asked %d) in %d restarts" % (nconv, args.nev, its))
    say("timings_s: load=%.3f setup(factorisation)=%.3f solve=%.3f" % (t_load, t_setup, t_solve))
    say("index,re_omega,im_omega,backward_error")
    for i, (w, be) in enumerate(rows):
        say("%d,%.16e,%.16e,%.3e" % (i, w.real, w.imag, be))
    if rows:
        say("max backward error %.3e" % max(b for _, b in rows))

    if rank == 0 and args.csv:
        with open(args.csv, "w") as f:
            f.write("index,re_omega,im_omega,backward_error\n")
            for i, (w, be) in enumerate(rows):
                f.write("%d,%.16e,%.16e,%.3e\n" % (i, w.real, w.imag, be))

    if rank == 0 and args.compare:
        ref = []
        with open(args.compare) as f:
            for line in f:
                if line.startswith("#") or line.startswith("index"):
                    continue
                p = line.strip().split(",")
                if len(p) >= 3:
                    ref.append(complex(float(p[1]), float(p[2])))
        ref.sort(key=lambda w: abs(w - args.target))
        got = [w for w, _ in rows]
        # each grainwave mode matched to the nearest unused SLEPc root
        used = [False] * len(got)
        found, worst, missed = 0, 0.0, []
        for w in ref:
            free = [j for j in range(len(got)) if not used[j]]
            if not free:
                missed.append(w)
                continue
            j = min(free, key=lambda j: abs(got[j] - w))
            rel = abs(got[j] - w) / abs(w)
            if rel <= 1e-8:
                used[j] = True
                found += 1
                worst = max(worst, rel)
            else:
                missed.append(w)
        radius = max(abs(w - args.target) for w in ref) if ref else 0.0
        extra = [
            got[j]
            for j in range(len(got))
            if not used[j] and abs(got[j] - args.target) < radius * (1 - 1e-8)
        ]
        say(
            "compare: %d of %d grainwave modes found by SLEPc (relative difference <= 1e-8), "
            "max relative difference %.3e" % (found, len(ref), worst)
        )
        if missed:
            say(
                "compare: SLEPc missed %d grainwave modes, e.g. %s (members of degenerate "
                "clusters: single-vector Krylov finds such multiplicities slowly; raise --nev/--ncv)"
                % (len(missed), ", ".join("%.12g%+.12gj" % (w.real, w.imag) for w in missed[:3]))
            )
        say(
            "compare: %d SLEPc roots nearer the target than grainwave's farthest mode are not "
            "in grainwave's list%s"
            % (
                len(extra),
                (": " + ", ".join("%.12g%+.12gj" % (w.real, w.imag) for w in extra[:3]))
                if extra
                else "",
            )
        )


if __name__ == "__main__":
    main()
