#!/usr/bin/env python3
"""Baseline for the Bloch benchmark: batched numpy eig of the 12x12 companion matrices.

Builds Kbar(k), Dbar(k) (eq. 4-5, pair form, vectorised over k) for N k-points of an FCC
sweep and times np.linalg.eig on the stacked companion matrices (eigenvalues and vectors),
median of R runs. Compare with `cargo run --release --example bench_bloch`.

    pip install numpy && python3 benches/numpy_companion.py [N] [R]
"""
import sys, time
import numpy as np

def fcc_pairs():
    h = 1 / np.sqrt(2)
    return np.array([[h, h, 0], [h, -h, 0], [h, 0, h], [h, 0, -h], [0, h, h], [0, h, -h]])

def cross_mat(n):
    return np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])

def companions(ks, zeta=0.05, rk=1.0, rd=0.5, q=0.4):
    kn, kt, dn, dt = 1.0, rk, 2 * zeta, 2 * zeta * rd
    N = len(ks)
    K = np.zeros((N, 6, 6), complex); D = np.zeros((N, 6, 6), complex)
    for n in fcc_pairs():
        half = ks @ n
        s, c = np.sin(half), np.cos(half)
        nn = np.outer(n, n); I = np.eye(3); nx = cross_mat(n)
        for (M, a, b) in ((K, kn, kt), (D, dn, dt)):
            S = a * nn + b * (I - nn)
            M[:, :3, :3] += 4 * (s * s)[:, None, None] * S
            M[:, :3, 3:] += 1j * (4 * s * c * b)[:, None, None] * nx
            M[:, 3:, :3] += 1j * (4 * s * c * b)[:, None, None] * nx
            M[:, 3:, 3:] += 4 * (c * c)[:, None, None] * b * (I - nn)
    m = np.array([1, 1, 1, q, q, q])
    A = np.zeros((N, 12, 12), complex)
    A[:, :6, 6:] = np.eye(6)
    A[:, 6:, :6] = -K / m[None, :, None]
    A[:, 6:, 6:] = -D / m[None, :, None]
    return A

def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100000
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    khat = np.logspace(-3, 0, n)
    ks = np.zeros((n, 3)); ks[:, 2] = np.pi * khat / 2
    A = companions(ks)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        w, v = np.linalg.eig(A)
        times.append(time.perf_counter() - t)
    med = sorted(times)[len(times) // 2]
    try:
        from threadpoolctl import threadpool_info
        libs = ", ".join(f"{i['internal_api']} {i.get('num_threads')} threads" for i in threadpool_info())
    except Exception:
        libs = "threadpoolctl not installed"
    print(f"numpy {np.__version__} ({libs}): {n} companion eigs (12x12 complex, with vectors) in {med:.3f} s median -> {n / med:.0f} k-points/s")

if __name__ == "__main__":
    main()
