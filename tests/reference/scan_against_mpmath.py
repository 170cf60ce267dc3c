#!/usr/bin/env python3
"""Random points solved alone by `grainwave bloch --all-roots` against the 60-digit reference.

Each point is a random lattice and law (zeta log-uniform in [1e-9, MAX], 0 for a tenth; rK and
rD log-uniform in [1e-3, MAX], 0 for 15 % each; Q in [0.05, 20]) and a random wave vector
(|R k| log-uniform in [1e-6, 4]), solved by the CLI as a user's `--k` request would be. Every
root is held to the issue's targets: 1e-13 relative in w, exact zeros within 1e-12, and Im w
to 1e-11 relative where Im w > 1e3 eps |w|, and roots within 1e-6 of another (which coalesce
at critical damping) to the sqrt(eps) limit, 1e-7.

A root beyond a target is also held to the exact roots of the very matrices grainwave
solves (its real form, in double, printed by `examples/bloch_point_matrices.rs`): where it meets
the target against them, the miss comes from rounding the matrices to double, which no solver
given double matrices avoids, and the line says `data-limited`.

    pip install mpmath
    cargo build --release --bin grainwave --example bloch_point_matrices
    python3 tests/reference/scan_against_mpmath.py SEED COUNT [MAX]

Prints each point beyond a target (flagged where the solver itself reported that the point
failed its completeness checks: `verified` false) and a summary line. GW=path picks another
binary.
"""
import json, math, os, random, subprocess, sys
from multiprocessing import Pool

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import mpmath as mp
from bloch_mpmath import roots, roots_of_matrices

TARGET = os.path.join(HERE, '..', '..', 'target', 'release')
EXE = os.environ.get('GW', os.path.join(TARGET, 'grainwave'))
MATRICES = os.path.join(TARGET, 'examples', 'bloch_point_matrices')
EPS = 2.0 ** -52


def lu(r, a, b):
    return math.exp(math.log(a) + r.random() * (math.log(b) - math.log(a)))


def draw(seed, i, mx):
    r = random.Random(seed * 1000003 + i)
    lat = r.choice(['fcc', 'bcc', 'sc'])
    zeta = 0.0 if r.random() < 0.1 else lu(r, 1e-9, mx)
    rk = 0.0 if r.random() < 0.15 else lu(r, 1e-3, mx)
    rd = 0.0 if r.random() < 0.15 else lu(r, 1e-3, mx)
    q = lu(r, 0.05, 20.0)
    d = [r.gauss(0, 1) for _ in range(3)]
    nd = math.sqrt(sum(v * v for v in d))
    kk = lu(r, 1e-6, 4.0)
    return lat, zeta, rk, rd, q, [kk * v / nd for v in d]


def worst_miss(got, ref):
    """(factor beyond the target, description, reference root) of the worst root."""
    worst = (0.0, '', None)
    used = set()
    # the largest first, so that tiny roots do not steal partners
    for w in sorted(ref, key=abs, reverse=True):
        j = min((j for j in range(len(got)) if j not in used), key=lambda j: abs(got[j] - w))
        used.add(j)
        g = got[j]
        gap = min(abs(w - v) for v in ref if v is not w)
        if abs(w) < 1e-12:
            e, what = abs(g) / 1e-12, f'zero root got {g}'
        elif gap <= 1e-6 * abs(w):
            # coalescing (or degenerate) roots: the sqrt(eps) limit, 1e-7, as in the tests
            e, what = abs(g - w) / abs(w) / 1e-7, f'coalescing root {w} got {g}'
        else:
            e, what = abs(g - w) / abs(w) / 1e-13, f'root {w} got {g}'
            if w.imag > 1e3 * EPS * abs(w):
                ei = abs(g.imag - w.imag) / w.imag / 1e-11
                if ei > e:
                    e, what = ei, f'Im w of {w} got {g.imag!r}'
        if e > worst[0]:
            worst = (e, what, w)
    return worst


def own_matrix_roots(args):
    """The exact roots w of the double matrices grainwave solves at this point."""
    lat, zeta, rk, rd, q, k = args
    cmd = [MATRICES, lat, repr(zeta), repr(rk), repr(rd), repr(q)] + [repr(v) for v in k]
    out = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    # the mass diagonal is [1, 1, 1, Q, Q, Q] there too
    roots_w = roots_of_matrices(mp.matrix(out['stiffness']), mp.matrix(out['damping']), q)
    return [complex(*w) for w in roots_w]


def one(args):
    lat, zeta, rk, rd, q, k = args
    cmd = [EXE, 'bloch', '--lattice', lat, '--zeta', repr(zeta), '--rk', repr(rk), '--rd', repr(rd),
           '--q', repr(q), '--k', ','.join(repr(v) for v in k), '--all-roots', '--format', 'json']
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        return args, None, out.stderr.strip()
    point = json.loads(out.stdout)['points'][0]
    got = [complex(*m['omega']) for m in point['modes']]
    ref = [complex(*w) for w in roots(lat, zeta, rk, rd, q, k)]
    e, what, _ = worst_miss(got, ref)
    if e <= 1.0:
        return args, (e, what, None, True), None
    # the same roots against the exact roots of grainwave's own double matrices
    own = own_matrix_roots(args)
    return args, (e, what, worst_miss(got, own)[0], point['verified']), None


def main():
    seed, count = int(sys.argv[1]), int(sys.argv[2])
    mx = float(sys.argv[3]) if len(sys.argv) > 3 else 100.0
    pts = [draw(seed, i, mx) for i in range(count)]
    beyond, limited, flagged, errors = 0, 0, 0, 0
    with Pool(os.cpu_count() or 1) as pool:
        for args, res, err in pool.imap_unordered(one, pts, chunksize=4):
            if res is None:
                errors += 1
                print(f'error: {args}: {err}')
                continue
            e, what, own, verified = res
            if e <= 1.0:
                continue
            beyond += 1
            tag = f' [against the exact roots of its own double matrices: {own:.2f}x]'
            if own <= 1.0:
                limited += 1
                tag = f' [data-limited: {own:.2f}x the target against its own double matrices]'
            if not verified:
                flagged += 1
                tag += ' [flagged: the point failed its completeness checks]'
            print(f'{e:.2f}x the target: {args}: {what}{tag}')
    print(f'seed {seed}, max {mx:g}: {count} points, {beyond} beyond a target '
          f'({limited} of them data-limited, {flagged} flagged by the solver), {errors} errors')


if __name__ == '__main__':
    main()
