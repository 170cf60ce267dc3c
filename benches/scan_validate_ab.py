#!/usr/bin/env python3
"""Random `grainwave validate` cases run by two builds side by side (an A/B check of a solver
change): periodic FCC/BCC/SC blocks of 1-4 cells per axis, zeta 0-3, rK and rD
0-3 (zeros included), Q 0.1-2, a target (0 included) with nev 1-30 or a window, a third
with --general. Prints each case's exit status and time for both builds, marks cases whose
statuses differ, and counts failures (exit status 2: a mode off its Bloch root, or a Bloch
root missing).

    python3 benches/scan_validate_ab.py BASE_BINARY NEW_BINARY [SEED] [CASES] [CELLS] [windows]

CELLS (default 1:4) is the range of cells per axis, e.g. 4:6 for larger blocks; `windows`
makes every case a window (the strip search's scan).

e.g. a worktree build of the previous commit against target/release/grainwave.
"""
import random, subprocess, time, sys
if len(sys.argv) < 3:
    sys.exit(__doc__)
random.seed(int(sys.argv[3]) if len(sys.argv) > 3 else 14)
n = int(sys.argv[4]) if len(sys.argv) > 4 else 40
lo, hi = (int(v) for v in (sys.argv[5] if len(sys.argv) > 5 else "1:4").split(":"))
windows_only = len(sys.argv) > 6 and sys.argv[6] == "windows"
bins = {"base": sys.argv[1], "new": sys.argv[2]}
res = {"base": [], "new": []}
total = {"base": 0.0, "new": 0.0}
for c in range(n):
    lat = random.choice(["fcc", "bcc", "sc"])
    cells = ",".join(str(random.randint(lo, hi)) for _ in range(3))
    zeta = random.choice([0.0, 0.01, 0.3, 1.0, round(random.uniform(0, 3), 3)])
    rk = random.choice([0.0, round(random.uniform(0, 3), 3), 1.0])
    rd = random.choice([0.0, round(random.uniform(0, 3), 3), 0.5])
    q = round(random.uniform(0.1, 2), 3)
    args = ["validate", "--lattice", lat, "--cells", cells, "--zeta", str(zeta), "--rk", str(rk), "--rd", str(rd), "--q", str(q)]
    if windows_only or random.random() < 0.25:
        a = round(random.uniform(0, 2), 3); b = round(a + random.uniform(0.02, 0.3), 3)
        args += ["--window", f"{a}:{b}"]
    else:
        args += ["--target", str(random.choice([0.0, round(random.uniform(0, 3), 3)])), "--nev", str(random.randint(1, 30))]
    if random.random() < 0.33:
        args.append("--general")
    line = []
    for k, b in bins.items():
        t = time.time()
        try:
            p = subprocess.run([b] + args, capture_output=True, text=True, timeout=120)
            rc = p.returncode
        except subprocess.TimeoutExpired:
            rc = "timeout"
        dt = time.time() - t
        total[k] += dt
        res[k].append(rc)
        line.append(f"{k} rc={rc} {dt:.2f}s")
    flag = "" if res["base"][-1] == res["new"][-1] else "  <-- DIFFERENT"
    print(f"{c:3d} {' '.join(args[1:])}: {'; '.join(line)}{flag}", flush=True)
for k in bins:
    print(k, "failures:", sum(1 for r in res[k] if r != 0), f"total {total[k]:.1f} s")
