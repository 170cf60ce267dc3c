#!/usr/bin/env python3
"""The scipy anchor for examples/bench_finite.rs: the same FCC blocks, M, D, K assembled
here in numpy, one SuperLU factorisation of Q(s) = s^2 M + s D + K at s = j what0 (by default MMD on
A^T + A; symmetric mode, pivot threshold 0.01), and ARPACK
`eigs` (shift-invert, which='LM') on the 2n linearisation, nev = 20 near what0 = 1, tol 1e-10,
zeta = 0.05, rK = 1, rD = 0.5, Q = 0.4.

    python3 benches/scipy_finite.py periodic 8 [--permc ND|MMD_AT_PLUS_A|COLAMD|...]

--permc ND is the anchor of the issue: a geometric nested dissection (the same rule as
grainwave's), applied symmetrically before SuperLU, which then keeps the order (NATURAL).

Prints one CSV row: boundary,N,dof,assembly_s,factor_s,iteration_s,total_s,peak_mb,
worst_backward_error,modes,applications,permc. Run one case per process (peak memory is the
process's ru_maxrss).
"""
import resource
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def fcc_block(n, periodic):
    basis = np.array([[0, 0, 0], [0, 1, 1], [1, 0, 1], [1, 1, 0]])
    a = 2.0 * np.sqrt(2.0)
    cells = np.array([[i, j, k] for i in range(n) for j in range(n) for k in range(n)])
    sites = (2 * cells[:, None, :] + basis[None, :, :]).reshape(-1, 3)
    ext = 2 * n
    index = -np.ones((ext, ext, ext), dtype=np.int64)
    index[sites[:, 0], sites[:, 1], sites[:, 2]] = np.arange(len(sites))
    offs = np.array([[1, 1, 0], [1, -1, 0], [1, 0, 1], [1, 0, -1], [0, 1, 1], [0, 1, -1]])
    normals = offs / np.sqrt(2.0)
    ps, qs, ns = [], [], []
    for o, nv in zip(offs, normals):
        t = sites + o
        if periodic:
            t = t % ext
            ok = np.ones(len(sites), dtype=bool)
        else:
            ok = np.all((t >= 0) & (t < ext), axis=1)
        q = index[t[ok, 0] % ext, t[ok, 1] % ext, t[ok, 2] % ext]
        ps.append(np.nonzero(ok)[0])
        qs.append(q)
        ns.append(np.repeat(nv[None, :], ok.sum(), axis=0))
    return len(sites), np.concatenate(ps), np.concatenate(qs), np.concatenate(ns), sites


def nested_dissection(sites, p, q, leaf=24):
    """Geometric nested dissection of the sphere graph (the same rule as grainwave's
    `Ordering::nested_dissection`): split a set at the coordinate median of its longest axis,
    the separator is the part of the lower half touching the upper half (on a periodic axis the
    wrap-around contacts make it two layers); halves first, separator last; 6 DOFs per sphere."""
    ns_ = len(sites)
    adj = sp.coo_matrix((np.ones(len(p)), (p, q)), shape=(ns_, ns_)).tocsr()
    adj = ((adj + adj.T) > 0).tocsr()
    order = []
    stack = [(np.arange(ns_), False)]
    while stack:
        idx, emit = stack.pop()
        if emit:
            order.append(idx)
            continue
        if len(idx) <= leaf:
            order.append(idx)
            continue
        c = sites[idx]
        ax = int(np.argmax(c.max(0) - c.min(0)))
        med = np.median(c[:, ax])
        low = c[:, ax] < med
        if low.all() or not low.any():
            low = np.arange(len(idx)) < len(idx) // 2
        a, b = idx[low], idx[~low]
        inb = np.zeros(ns_, dtype=bool)
        inb[b] = True
        touch = np.asarray(adj[a][:, inb].sum(1)).ravel() > 0
        sep, a = a[touch], a[~touch]
        # pushed in reverse: a first, then b, then the separator
        stack.append((sep, True))
        stack.append((b, False))
        stack.append((a, False))
    sphere = np.concatenate(order)
    return (6 * sphere[:, None] + np.arange(6)).ravel()


def assemble(ns_, p, q, nrm, kn, kt, dn, dt, qf):
    c = len(p)
    nn = nrm[:, :, None] * nrm[:, None, :]
    eye = np.eye(3)[None]
    nx = np.zeros((c, 3, 3))
    nx[:, 0, 1], nx[:, 0, 2] = -nrm[:, 2], nrm[:, 1]
    nx[:, 1, 0], nx[:, 1, 2] = nrm[:, 2], -nrm[:, 0]
    nx[:, 2, 0], nx[:, 2, 1] = -nrm[:, 1], nrm[:, 0]
    g = np.concatenate([np.broadcast_to(eye, (c, 3, 3)), -nx, -np.broadcast_to(eye, (c, 3, 3)), -nx], axis=2)
    dof = np.concatenate([6 * p[:, None] + np.arange(6), 6 * q[:, None] + np.arange(6)], axis=1)
    rows = np.repeat(dof[:, :, None], 12, axis=2).ravel()
    cols = np.repeat(dof[:, None, :], 12, axis=1).ravel()
    n = 6 * ns_
    mats = []
    for a, b in [(kn, kt), (dn, dt)]:
        s = (a - b) * nn + b * eye
        blk = np.einsum("cki,ckl,clj->cij", g, s, g)
        mats.append(sp.coo_matrix((blk.ravel(), (rows, cols)), shape=(n, n)).tocsc())
    m = np.tile([1, 1, 1, qf, qf, qf], ns_).astype(float)
    return mats[0], mats[1], m


def main():
    bd, n = sys.argv[1], int(sys.argv[2])
    permc = "MMD_AT_PLUS_A"
    if "--permc" in sys.argv:
        permc = sys.argv[sys.argv.index("--permc") + 1]
    zeta, rk, rd, qf = 0.05, 1.0, 0.5, 0.4
    t0 = time.perf_counter()
    ns_, p, q, nrm, sites = fcc_block(n, bd == "periodic")
    k, d, m = assemble(ns_, p, q, nrm, 1.0, rk, 2 * zeta, 2 * zeta * rd, qf)
    dof = 6 * ns_
    t1 = time.perf_counter()
    s = 1j * 1.0
    mm = sp.diags(m)
    qs = (s * s * mm + s * d + k).tocsc()
    # SymmetricMode with a small pivot threshold keeps the symmetric ordering (Q(s) is complex
    # symmetric); it was ~2x faster than the defaults on these blocks
    if permc == "ND":
        # our own nested dissection applied symmetrically; SuperLU then keeps the order
        perm = nested_dissection(sites, p, q)
        qp = qs[perm][:, perm].tocsc()
        lu0 = spla.splu(qp, permc_spec="NATURAL", diag_pivot_thresh=0.01, options=dict(SymmetricMode=True))

        class Permuted:
            def solve(self, b):
                y = lu0.solve(b[perm])
                x = np.empty_like(y)
                x[perm] = y
                return x

        lu = Permuted()
    else:
        lu = spla.splu(qs, permc_spec=permc, diag_pivot_thresh=0.01, options=dict(SymmetricMode=True))
    t2 = time.perf_counter()
    count = [0]
    dsm = (d + s * mm).tocsr()

    def mv(z):
        count[0] += 1
        u, v = z[:dof], z[dof:]
        x = -lu.solve(m * v + dsm @ u)
        return np.concatenate([x, u + s * x])

    op = spla.LinearOperator((2 * dof, 2 * dof), matvec=mv, dtype=complex)
    th, vec = spla.eigs(op, k=20, which="LM", tol=1e-10)
    t3 = time.perf_counter()
    lam = s + 1.0 / th
    nm, nd, nk = np.linalg.norm(m), sp.linalg.norm(d), sp.linalg.norm(k)
    worst = 0.0
    for j in range(len(lam)):
        x = vec[:dof, j]
        r = lam[j] ** 2 * (m * x) + lam[j] * (d @ x) + k @ x
        a = abs(lam[j])
        worst = max(worst, np.linalg.norm(r) / ((a * a * nm + a * nd + nk) * np.linalg.norm(x)))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"{bd},{n},{dof},{t1-t0:.3f},{t2-t1:.3f},{t3-t2:.3f},{t3-t0:.3f},{peak:.0f},{worst:.2e},{len(lam)},{count[0]},{permc}")
    if "--omegas" in sys.argv:
        for w in sorted(-1j * lam, key=lambda w: abs(w - 1.0)):
            print(f"  {w.real:.12f} {w.imag:.12f}")


if __name__ == "__main__":
    main()
