#!/usr/bin/env python3
"""Convert a shatter sample folder (particles.csv, bonds.csv) into a LAMMPS BPM case.

Writes DATA (atom_style bpm/sphere, with every bond of the sample) and IN (the input script):
bond_style bpm/rotational with stiffnesses of the same order as shatter's beams, pair_style
granular Hertz (hertz/material) with viscous tangential friction, a granular wall at z = 0,
fix nve/bpm/sphere, every particle at -V m/s along z, time step DT, STEPS steps.

Bonded pairs: by default, LAMMPS's usual BPM set-up (`special_bonds lj 0 1 1`), in which a
bonded pair exerts no pair force, as shatter with `interaction.bonded_contacts = false`. With
--bonded-contacts, the pair style is overlaid on the bonds (`bond_style bpm/rotational
overlay/pair yes`, `special_bonds lj/coul 1 1 1`), so overlapping bonded pairs also touch, as
in shatter's default model (MODEL.md section 2).

The sample is placed exactly as `shatter` places it (centred on the z axis, its lowest surface
1e-3 radius above the plate), so both codes start the same impact. SI units throughout.
Used by bench/peer/run.sh; a benchmark, not part of the test suite.
"""
import argparse
import csv
import math


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sample")
    ap.add_argument("--data", required=True)
    ap.add_argument("--input", required=True)
    ap.add_argument("--velocity", type=float, default=80.0)
    ap.add_argument("--dt", type=float, default=2e-8)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--bonded-contacts", action="store_true",
                    help="bonded pairs also interact through the granular pair style")
    a = ap.parse_args()

    with open(f"{a.sample}/particles.csv") as f:
        rows = list(csv.DictReader(f))
    pos = [(float(r["x"]), float(r["y"]), float(r["z"])) for r in rows]
    rad = [float(r["radius"]) for r in rows]
    with open(f"{a.sample}/bonds.csv") as f:
        bonds = [(int(r["i"]), int(r["j"])) for r in csv.DictReader(f)]

    # Same placement as shatter's Impact::prepare (the sample is not turned).
    n = len(pos)
    cx = sum(p[0] for p in pos) / n
    cy = sum(p[1] for p in pos) / n
    bottom = min(p[2] - r for p, r in zip(pos, rad))
    dz = 1e-3 * min(rad) - bottom
    pos = [(x - cx, y - cy, z + dz) for x, y, z in pos]

    rho = 3000.0
    d = 2.0 * rad[0]
    top = max(p[2] for p in pos)
    span = max(max(abs(p[0]), abs(p[1])) for p in pos)
    m = span + 20 * d
    deg = [0] * n
    for i, j in bonds:
        deg[i] += 1
        deg[j] += 1
    with open(a.data, "w") as f:
        f.write("shatter hcp sphere (bench/peer)\n\n")
        f.write(f"{n} atoms\n{len(bonds)} bonds\n1 atom types\n1 bond types\n")
        f.write(f"{max(deg) + 2} extra bond per atom\n\n")
        f.write(f"{-m:.9e} {m:.9e} xlo xhi\n{-m:.9e} {m:.9e} ylo yhi\n")
        f.write(f"{-10 * d:.9e} {top + 40 * d:.9e} zlo zhi\n\n")
        f.write("Atoms # bpm/sphere\n\n")
        for k, ((x, y, z), r) in enumerate(zip(pos, rad)):
            f.write(f"{k + 1} 1 1 {2 * r:.17g} {rho:.17g} {x:.17g} {y:.17g} {z:.17g}\n")
        f.write("\nVelocities\n\n")
        for k in range(n):
            f.write(f"{k + 1} 0 0 {-a.velocity:.17g} 0 0 0\n")
        f.write("\nBonds\n\n")
        for k, (i, j) in enumerate(bonds):
            f.write(f"{k + 1} 1 {i + 1} {j + 1}\n")

    # Table I: beams E = G = 6 GPa, diameter 0.5 mm, length L = d; elements E = 3 GPa, nu = 0.2.
    e_b, g_b, db, length = 6e9, 6e9, 0.5e-3, d
    area = math.pi * db**2 / 4
    i_b = math.pi * db**4 / 64
    k_r = e_b * area / length  # axial, N/m
    k_s = 12 * e_b * i_b / length**3  # transverse (beam shear), N/m
    k_t = g_b * 2 * i_b / length  # torsion, N m / rad
    k_b = e_b * i_b / length  # bending, N m / rad
    eps_th = 0.02
    theta_th = math.radians(3.5)
    f_rc = k_r * eps_th * length  # axial force at the strain threshold
    # Shatter's rule (eps / eps_th)^2 + theta / theta_th >= 1 has no shear or torsion term; a
    # transverse offset of theta_th L bends a beam by about theta_th, and torsion never breaks.
    f_sc = k_s * theta_th * length
    tau_tc = 1e3 * k_t * theta_th
    tau_bc = k_b * theta_th
    g = 1e-4  # kg/s, Table I's gamma: bond axial and shear damping, contact normal damping
    # (`damping velocity`: F = -g v_n) and viscous friction (x_gamma_t = 1: gamma_t = g)
    g_rot = g * (0.5 * d) ** 2  # the same damping at the lever arm r: N m s / rad
    skin = 0.25 * d  # shatter's default Verlet skin
    if a.bonded_contacts:
        special = "lj/coul 1.0 1.0 1.0"
        overlay = " overlay/pair yes"
    else:
        special = "lj 0.0 1.0 1.0 coul 1.0 1.0 1.0"
        overlay = ""
    with open(a.input, "w") as f:
        f.write(f"""# LAMMPS BPM peer of `shatter bench --sample` (bench/peer/run.sh writes this file)
units           si
dimension       3
boundary        f f f
atom_style      bpm/sphere
atom_modify     map array
newton          on off
comm_modify     vel yes
# The box is tallest in z (room above the sample), so LAMMPS's default grid for 2 ranks would
# cut it in z above the sphere and leave one rank with every atom: cut in x and y only.
processors      * * 1
special_bonds   {special}
read_data       {a.data}
pair_style      granular
pair_coeff      * * hertz/material 3e9 {g} 0.2 tangential linear_nohistory 1.0 1.0 damping velocity
bond_style      bpm/rotational{overlay}
bond_coeff      1 {k_r:.9g} {k_s:.9g} {k_t:.9g} {k_b:.9g} {f_rc:.9g} {f_sc:.9g} {tau_tc:.9g} {tau_bc:.9g} {g} {g} {g_rot:.9g} {g_rot:.9g}
fix             1 all nve/bpm/sphere
fix             3 all wall/gran granular hertz/material 1e12 {g} 0.2 tangential linear_nohistory 1.0 1.0 damping velocity zplane 0.0 NULL
neighbor        {skin:.9g} bin
neigh_modify    every 1 delay 0 check yes
timestep        {a.dt:.9g}
thermo          {max(a.steps // 4, 1)}
compute         nb all nbond/atom
compute         sb all reduce sum c_nb
thermo_style    custom step atoms c_sb ke cpu
thermo_modify   lost ignore lost/bond ignore
run             {a.steps}
""")
    print(f"lammps case: {n} atoms, {len(bonds)} bonds, bonded contacts {a.bonded_contacts} -> "
          f"{a.data}, {a.input}")


if __name__ == "__main__":
    main()
