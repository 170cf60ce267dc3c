#!/usr/bin/env python3
"""Extended-precision reference roots of the Bloch QEP (Kruyt 2012, eq. 4-5, 4-7).

Independent of grainwave's numerics: eq. 4-5 is evaluated literally, term by term over all Z
contacts with xi = exp(-j 2 R k.n) and exact (symbolic-precision) normals, and the 12 roots of
det(-w^2 M + j w Dbar + Kbar) = 0 come from mpmath's eig of the companion linearisation at 60
significant digits. Wave vectors are stored as the exact bits of the doubles grainwave is given.

Run:  pip install mpmath && python3 tests/reference/bloch_mpmath.py > tests/reference/bloch_roots.json
"""
import json, struct, sys
import mpmath as mp

mp.mp.dps = 60

def fbits(x):
    return struct.unpack('<Q', struct.pack('<d', x))[0]

def normals(lattice):
    out = []
    if lattice == 'fcc':
        h = 1 / mp.sqrt(2)
        for a, b in [(1, 1), (1, -1), (-1, 1), (-1, -1)]:
            out += [(a * h, b * h, 0), (a * h, 0, b * h), (0, a * h, b * h)]
    elif lattice == 'bcc':
        t = 1 / mp.sqrt(3)
        out = [(a * t, b * t, c * t) for a in (1, -1) for b in (1, -1) for c in (1, -1)]
    elif lattice == 'sc':
        for i in range(3):
            for s in (1, -1):
                n = [0, 0, 0]; n[i] = s; out.append(tuple(n))
    return [tuple(mp.mpf(v) for v in n) for n in out]

def cross_mat(n):
    return mp.matrix([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])

def bloch_matrices(lattice, kn, kt, dn, dt, k):
    K = mp.zeros(6, 6); D = mp.zeros(6, 6)
    for n in normals(lattice):
        kd = sum(mp.mpf(k[i]) * n[i] for i in range(3))
        xi = mp.exp(-2j * kd)
        N = cross_mat(n)
        nn = mp.matrix(3, 3)
        for i in range(3):
            for j in range(3):
                nn[i, j] = n[i] * n[j]
        I3 = mp.eye(3)
        left = mp.zeros(6, 3); right = mp.zeros(3, 6)
        for i in range(3):
            left[i, i] = 1
            right[i, i] = 1 - xi
            for j in range(3):
                left[3 + i, j] = N[i, j]
                right[i, 3 + j] = -(1 + xi) * N[i, j]
        SK = (kn - kt) * nn + kt * I3
        SD = (dn - dt) * nn + dt * I3
        K = K + left * SK * right
        D = D + left * SD * right
    return K, D

def roots(lattice, zeta, rk, rd, q, k):
    kn, kt, dn, dt = mp.mpf(1), mp.mpf(rk), 2 * mp.mpf(zeta), 2 * mp.mpf(zeta) * mp.mpf(rd)
    K, D = bloch_matrices(lattice, kn, kt, dn, dt, k)
    m = [1, 1, 1, q, q, q]
    # lambda = j w: lambda^2 M + lambda D + K = 0; companion [[0, I], [-M^-1 K, -M^-1 D]]
    A = mp.zeros(12, 12)
    for i in range(6):
        A[i, 6 + i] = 1
        for j in range(6):
            A[6 + i, j] = -K[i, j] / m[i]
            A[6 + i, 6 + j] = -D[i, j] / m[i]
    ev = mp.eig(A, left=False, right=False)
    ws = [(-1j) * l for l in ev]  # w = -j lambda
    return [[float(mp.re(w)), float(mp.im(w))] for w in ws]

def main():
    cases = []
    a_fcc, a_bcc, a_sc = 2 * 2 ** 0.5, 4 / 3 ** 0.5, 2.0
    import math
    corners = {
        'fcc': {'X': (0, 1, 0), 'L': (0.5, 0.5, 0.5), 'W': (0.5, 1, 0), 'K': (0.75, 0.75, 0)},
        'bcc': {'H': (0, 1, 0), 'N': (0.5, 0.5, 0), 'P': (0.5, 0.5, 0.5)},
        'sc': {'X': (0, 0.5, 0), 'M': (0.5, 0.5, 0), 'R': (0.5, 0.5, 0.5)},
    }
    edge = {'fcc': a_fcc, 'bcc': a_bcc, 'sc': a_sc}
    laws = {
        'nonprop': (0.05, 1.0, 0.5),
        'prop': (0.05, 1.0, 1.0),
        'undamped': (0.0, 1.0, 0.5),
        'light': (1e-8, 1.0, 0.5),
        'overdamped': (1.0, 1.0, 0.5),
        'rk0': (0.05, 0.0, 0.5),
        'free_rot': (0.05, 0.0, 0.0),
        'soft_shear': (0.05, 0.2, 2.0),
    }
    q = 0.4
    # critical damping of the FCC optical branch at k = 0 (proportional): zeta_c = sqrt(Q rK) / (4 rD)
    zc = math.sqrt(q * 1.0) / 4.0
    laws['near_critical_below'] = (zc - 1e-8, 1.0, 1.0)
    laws['near_critical_above'] = (zc + 1e-8, 1.0, 1.0)
    for lat in ('fcc', 'bcc', 'sc'):
        g = 2 * math.pi / edge[lat]
        ks = {'gamma': (0.0, 0.0, 0.0), 'tiny': (0.0, 0.0, 1e-6), 'tiny_oblique': (3e-7, -6e-7, 2e-7),
              'mid': (0.0, 0.0, 0.3), 'generic': (0.31, -0.77, 1.13)}
        for name, f in corners[lat].items():
            ks[name] = (g * f[0], g * f[1], g * f[2])
        for lname, (zeta, rk, rd) in laws.items():
            if lname.startswith('near_critical') and lat != 'fcc':
                continue
            for kname, k in ks.items():
                k = tuple(float(v) for v in k)
                cases.append({
                    'lattice': lat, 'law': lname, 'zeta': zeta, 'rk': rk, 'rd': rd, 'q': q,
                    'kname': kname, 'k': list(k), 'k_bits': [fbits(v) for v in k],
                    'zeta_bits': fbits(zeta), 'roots': roots(lat, zeta, rk, rd, q, k),
                })
                print(f'{lat} {lname} {kname}', file=sys.stderr)
    json.dump({'generator': 'tests/reference/bloch_mpmath.py', 'digits': mp.mp.dps, 'cases': cases}, sys.stdout, indent=1)

if __name__ == '__main__':
    main()
