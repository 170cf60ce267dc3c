#!/usr/bin/env python3
"""Fill of grainwave's geometric nested dissection against METIS's nested dissection, on the
sphere graph of an FCC block (each sphere is a 6x6 block of the matrix, so entries and flops
of the DOF-level factor are 36x and 216x these, for either ordering alike).

    pip install numpy scipy pymetis
    python3 benches/ordering_vs_metis.py periodic 8

Prints: block, spheres, then for each ordering the entries of the sphere-level Cholesky
factor (strictly below the diagonal) and sum of squared column counts (~ factor flops).
The symbolic factorisation is the textbook one: struct(L_j) = higher neighbours of j, united
with the structures of j's children in the elimination tree.
"""
import sys

import numpy as np
import pymetis
import scipy.sparse as sp

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from scipy_finite import fcc_block, nested_dissection  # noqa: E402


def symbolic_fill(adj, order):
    n = adj.shape[0]
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n)
    children, structs = {}, {}
    entries, flops = 0, 0.0
    for j in range(n):
        v = order[j]
        s = {int(pos[u]) for u in adj.indices[adj.indptr[v]:adj.indptr[v + 1]] if pos[u] > j}
        for c in children.pop(j, []):
            s |= structs.pop(c)
        s.discard(j)
        if s:
            children.setdefault(min(s), []).append(j)
        structs[j] = s
        entries += len(s)
        flops += len(s) ** 2
    return entries, flops


def main():
    boundary, n = sys.argv[1], int(sys.argv[2])
    ns_, p, q, _, sites = fcc_block(n, boundary == "periodic")
    adj = sp.coo_matrix((np.ones(len(p)), (p, q)), shape=(ns_, ns_)).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.int8).tocsr()
    adj.setdiag(0)
    adj.eliminate_zeros()
    ours = nested_dissection(sites, p, q)[::6] // 6
    perm, _ = pymetis.nested_dissection(
        adjacency=pymetis.CSRAdjacency(adj_starts=adj.indptr, adjacent=adj.indices)
    )
    a = symbolic_fill(adj, ours)
    m = symbolic_fill(adj, np.asarray(perm))
    print(f"{boundary} {n}: {ns_} spheres; geometric ND {a[0]} entries, {a[1]:.3e} flops; "
          f"METIS ND {m[0]} entries, {m[1]:.3e} flops; ratio {a[0] / m[0]:.3f}, {a[1] / m[1]:.3f}")


if __name__ == "__main__":
    main()
