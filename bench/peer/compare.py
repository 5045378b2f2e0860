#!/usr/bin/env python3
"""Side-by-side timing of shatter and LAMMPS BPM on the same samples (bench/peer/run.sh).

For each sample folder and each round, runs in this order: LAMMPS on 1 MPI rank, shatter on
1 thread, LAMMPS on 2 ranks, shatter on 2 threads, so every ratio comes from runs next to
each other in time. LAMMPS's time is its "Loop time" (the run loop, setup excluded); shatter's
is `shatter bench --from-start` (the step loop, setup excluded). Both divide by steps x initial
bonds. Prints one line per run and a summary (median, min-max over rounds); writes a CSV.
"""
import argparse
import csv
import os
import re
import statistics
import subprocess
import sys


def lammps_run(venv, case_in, np, log):
    env = dict(os.environ, LD_LIBRARY_PATH=f"{venv}/lib", OMP_NUM_THREADS="1")
    lmp = f"{venv}/lib/python3.11/site-packages/lammps/lmp"
    cmd = [f"{venv}/bin/mpirun", "-np", str(np), lmp, "-in", case_in, "-log", log, "-screen", "none"]
    subprocess.run(cmd, env=env, check=True)
    text = open(log).read()
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", text)
    if not m:
        sys.exit(f"no loop time in {log}")
    bonds_left = None
    rows = re.findall(r"^\s+(\d+)\s+(\d+)\s+(\d+)\s+\S+\s+\S+\s*$", text, re.M)
    if rows:
        bonds_left = int(rows[-1][2]) // 2
    return float(m.group(1)), int(m.group(3)), bonds_left


def shatter_run(exe, sample, threads, steps, dt, v, out_csv):
    cmd = [exe, "bench", "--sample", sample, "--from-start", "--threads", str(threads),
           "--steps", str(steps), "--dt", str(dt), "--velocity-m-s", str(v), "--csv", out_csv]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(out_csv) as f:
        r = next(csv.DictReader(f))
    return float(r["wall_s"]), int(r["broken"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--venv", required=True)
    ap.add_argument("--shatter", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--samples", nargs="+", required=True)
    ap.add_argument("--steps", nargs="+", type=int, required=True, help="steps per sample")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--cores", default="1,2")
    ap.add_argument("--dt", type=float, default=2e-8)
    ap.add_argument("--velocity", type=float, default=80.0)
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    cores = [int(c) for c in a.cores.split(",")]
    steps_of = dict(zip(a.samples, a.steps + [a.steps[-1]] * len(a.samples)))
    results = []  # (sample, n_p, n_b, code, cores, round, wall, ns, broken)
    out = open(f"{a.work}/peer_results.csv", "w")
    out.write("sample,particles,bonds,code,cores,round,steps,wall_s,ns_per_bond_step,broken\n")
    for s in a.samples:
        name = os.path.basename(s.rstrip("/"))
        data, inp = f"{a.work}/{name}.data", f"{a.work}/{name}.in"
        steps = steps_of[s]
        subprocess.run([sys.executable, f"{here}/make_lammps.py", s, "--data", data, "--input", inp,
                        "--velocity", str(a.velocity), "--dt", str(a.dt), "--steps", str(steps)],
                       check=True)
        n_p = sum(1 for _ in open(f"{s}/particles.csv")) - 1
        n_b = sum(1 for _ in open(f"{s}/bonds.csv")) - 1
        for rnd in range(a.rounds):
            for c in cores:
                wall, st, left = lammps_run(a.venv, inp, c, f"{a.work}/{name}.np{c}.r{rnd}.log")
                assert st == steps
                rec = (name, n_p, n_b, "lammps", c, rnd, steps, wall, 1e9 * wall / (steps * n_b),
                       (n_b - left) if left is not None else -1)
                results.append(rec)
                print("%-14s %7d %7d %-8s %d cores round %d: %8.2f s  %7.1f ns/bond-step  broken %d" %
                      (rec[0], rec[1], rec[2], rec[3], rec[4], rec[5], rec[7], rec[8], rec[9]), flush=True)
                out.write(",".join(str(x) for x in rec) + "\n")
                wall, broken = shatter_run(a.shatter, s, c, steps, a.dt, a.velocity,
                                           f"{a.work}/{name}.t{c}.r{rnd}.csv")
                rec = (name, n_p, n_b, "shatter", c, rnd, steps, wall, 1e9 * wall / (steps * n_b), broken)
                results.append(rec)
                print("%-14s %7d %7d %-8s %d cores round %d: %8.2f s  %7.1f ns/bond-step  broken %d" %
                      (rec[0], rec[1], rec[2], rec[3], rec[4], rec[5], rec[7], rec[8], rec[9]), flush=True)
                out.write(",".join(str(x) for x in rec) + "\n")
                out.flush()
    print()
    print("| sample | particles | bonds | steps | cores | LAMMPS ns/bond-step | shatter ns/bond-step | "
          "LAMMPS/shatter (per round) | shatter M bond-steps/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s in a.samples:
        name = os.path.basename(s.rstrip("/"))
        for c in cores:
            lam = [r for r in results if r[0] == name and r[3] == "lammps" and r[4] == c]
            sha = [r for r in results if r[0] == name and r[3] == "shatter" and r[4] == c]
            ratios = [l[8] / h[8] for l, h in zip(lam, sha)]
            fmt = lambda xs: "%.1f (%.1f-%.1f)" % (statistics.median(xs), min(xs), max(xs))
            print(f"| {name} | {lam[0][1]:,} | {lam[0][2]:,} | {lam[0][6]} | {c} | {fmt([l[8] for l in lam])} | "
                  f"{fmt([h[8] for h in sha])} | {fmt(ratios)} | {1e3 / statistics.median([h[8] for h in sha]):.1f} |")
    if 1 in cores and 2 in cores:
        print()
        for s in a.samples:
            name = os.path.basename(s.rstrip("/"))
            for code in ("lammps", "shatter"):
                one = [r[7] for r in results if r[0] == name and r[3] == code and r[4] == 1]
                two = [r[7] for r in results if r[0] == name and r[3] == code and r[4] == 2]
                eff = [o / (2 * t) for o, t in zip(one, two)]
                print(f"2-core efficiency {name} {code}: median {statistics.median(eff):.2f} "
                      f"(rounds: {', '.join('%.2f' % e for e in eff)})")


if __name__ == "__main__":
    main()
