#!/usr/bin/env python3
"""Side-by-side timing of shatter and LAMMPS BPM on the same samples (bench/peer/run.sh).

Two interaction sets, each run by both codes with the same interactions:
- `bonded`: overlapping bonded pairs also touch (Hertz contact beside the beam), shatter's
  default model (MODEL.md section 2); LAMMPS with `bond_style bpm/rotational overlay/pair yes`
  and `special_bonds lj/coul 1 1 1`;
- `unbonded`: bonded pairs exert only the bond, LAMMPS's usual BPM set-up (`special_bonds lj 0 1
  1`); shatter with `interaction.bonded_contacts = false` (`shatter bench --params`).

For each sample, round and core count, runs each set's LAMMPS then shatter, 1 core before 2,
so every ratio comes from runs next to each other in time. LAMMPS's time is its "Loop time"
(the run loop, setup excluded); shatter's is `shatter bench --from-start` (the step loop, setup
excluded). Both divide by steps x initial bonds. Prints one line per run and a summary
(median, min-max over rounds), which also pairs shatter's default with LAMMPS's usual set-up
(there shatter does more work); writes a CSV. The summary also gives the ratio of each code's
fastest run over the rounds: a host's load only ever slows a run, so on a shared machine the
fastest runs are the nearest to each code's unloaded speed, and that ratio the least moved by
which run the load happened to hit.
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


def shatter_run(exe, sample, threads, steps, dt, v, params, out_csv):
    cmd = [exe, "bench", "--sample", sample, "--from-start", "--threads", str(threads),
           "--steps", str(steps), "--dt", str(dt), "--velocity-m-s", str(v), "--csv", out_csv]
    if params:
        cmd += ["--params", params]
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
    ap.add_argument("--contacts", default="bonded,unbonded",
                    help="interaction sets to time: bonded, unbonded or both (comma-separated)")
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    cores = [int(c) for c in a.cores.split(",")]
    steps_of = dict(zip(a.samples, a.steps + [a.steps[-1]] * len(a.samples)))
    contacts = a.contacts.split(",")
    assert all(c in ("bonded", "unbonded") for c in contacts), a.contacts
    unbonded_params = f"{a.work}/unbonded.params.toml"
    with open(unbonded_params, "w") as f:
        f.write("[interaction]\nbonded_contacts = false\n")
    # (sample, n_p, n_b, code, contacts, cores, round, steps, wall, ns, broken)
    results = []
    out = open(f"{a.work}/peer_results.csv", "w")
    out.write("sample,particles,bonds,code,contacts,cores,round,steps,wall_s,ns_per_bond_step,"
              "broken\n")

    def record(rec):
        results.append(rec)
        print("%-14s %7d %7d %-8s %-8s %d cores round %d: %8.2f s  %7.1f ns/bond-step  broken %d" %
              (rec[0], rec[1], rec[2], rec[3], rec[4], rec[5], rec[6], rec[8], rec[9], rec[10]),
              flush=True)
        out.write(",".join(str(x) for x in rec) + "\n")
        out.flush()

    for s in a.samples:
        name = os.path.basename(s.rstrip("/"))
        steps = steps_of[s]
        data = f"{a.work}/{name}.data"
        inputs = {}
        for ct in contacts:
            inputs[ct] = f"{a.work}/{name}.{ct}.in"
            extra = ["--bonded-contacts"] if ct == "bonded" else []
            subprocess.run([sys.executable, f"{here}/make_lammps.py", s, "--data", data,
                            "--input", inputs[ct], "--velocity", str(a.velocity), "--dt", str(a.dt),
                            "--steps", str(steps)] + extra, check=True)
        n_p = sum(1 for _ in open(f"{s}/particles.csv")) - 1
        n_b = sum(1 for _ in open(f"{s}/bonds.csv")) - 1
        for rnd in range(a.rounds):
            for c in cores:
                for ct in contacts:
                    wall, st, left = lammps_run(a.venv, inputs[ct], c,
                                                f"{a.work}/{name}.{ct}.np{c}.r{rnd}.log")
                    assert st == steps
                    record((name, n_p, n_b, "lammps", ct, c, rnd, steps, wall,
                            1e9 * wall / (steps * n_b), (n_b - left) if left is not None else -1))
                    params = unbonded_params if ct == "unbonded" else None
                    wall, broken = shatter_run(a.shatter, s, c, steps, a.dt, a.velocity, params,
                                               f"{a.work}/{name}.{ct}.t{c}.r{rnd}.csv")
                    record((name, n_p, n_b, "shatter", ct, c, rnd, steps, wall,
                            1e9 * wall / (steps * n_b), broken))

    def runs(name, code, ct, c):
        return [r for r in results if r[:1] == (name,) and r[3:6] == (code, ct, c)]

    fmt = lambda xs: "%.1f (%.1f-%.1f)" % (statistics.median(xs), min(xs), max(xs))
    pairings = [(ct, ct) for ct in contacts]
    if set(contacts) == {"bonded", "unbonded"}:
        pairings.append(("bonded", "unbonded"))
    print()
    print("| sample | particles | bonds | steps | shatter / LAMMPS interactions | cores | "
          "LAMMPS ns/bond-step | shatter ns/bond-step | LAMMPS/shatter (per round) | "
          "fastest LAMMPS / fastest shatter | shatter M bond-steps/s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for s in a.samples:
        name = os.path.basename(s.rstrip("/"))
        for sha_ct, lam_ct in pairings:
            for c in cores:
                lam, sha = runs(name, "lammps", lam_ct, c), runs(name, "shatter", sha_ct, c)
                ratios = [l[9] / h[9] for l, h in zip(lam, sha)]
                print(f"| {name} | {lam[0][1]:,} | {lam[0][2]:,} | {lam[0][7]} | "
                      f"{sha_ct} / {lam_ct} | {c} | {fmt([l[9] for l in lam])} | {fmt([h[9] for h in sha])} | "
                      f"{fmt(ratios)} | {min(l[9] for l in lam) / min(h[9] for h in sha):.1f} | "
                      f"{1e3 / statistics.median([h[9] for h in sha]):.1f} |")
    if 1 in cores and 2 in cores:
        print()
        for s in a.samples:
            name = os.path.basename(s.rstrip("/"))
            for ct in contacts:
                for code in ("lammps", "shatter"):
                    one = [r[8] for r in runs(name, code, ct, 1)]
                    two = [r[8] for r in runs(name, code, ct, 2)]
                    eff = [o / (2 * t) for o, t in zip(one, two)]
                    print(f"2-core efficiency {name} {code} ({ct}): median "
                          f"{statistics.median(eff):.2f} (rounds: "
                          f"{', '.join('%.2f' % e for e in eff)}; fastest runs: "
                          f"{min(one) / (2 * min(two)):.2f})")


if __name__ == "__main__":
    main()
