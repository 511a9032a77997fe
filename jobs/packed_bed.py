#!/usr/bin/python3
"""Fixed-bed pressure drop against Ergun (issue 16, item 2): a packed bed of 2.5 mm spheres
(1300 kg/m^3, water) on the floor of a column, laterally periodic or walled, with the Ergun law
(coupling.drag = "ergun-wen-yu", Ergun below eps = 0.8) at inlet velocities from creeping flow
to 0.9 U_mf. The bed is a simple cubic lattice of touching spheres (eps = 1 - pi/6 = 0.4764),
16 d high, its layers aligned with fluid cells of 2 d, so every bed cell holds 8 spheres.

Each run reports the bed's pressure drop (fluid_diagnostics pressure_drop - rho g H, mean over
the last half of the run) against Ergun integrated over the simulated voidage profile,
sum_k h [150 mu (1 - eps_k)^2 U / (eps_k^3 d^2) + 1.75 rho (1 - eps_k) U^2 / (eps_k^3 d)]
(eps_k: the fluid's layer voidage at the end, layers below eps = 0.8), and against Ergun at the
lattice's voidage over the bed height.

  packed_bed.py [--exe build/px-hpc] [--np 1] [--out /tmp/packed_bed] [--u 0.02 0.3 0.9]
                [--walls periodic walled] [--bed-cells 8] [--end-time 0.3] [--profile]
                [--set key=value ...]
--u gives inlet velocities as fractions of the Ergun U_mf of the lattice.
"""
import argparse
import math
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import validate as V  # noqa: E402

D, RHO_P, RHO, MU = 2.5e-3, 1300.0, 1000.0, 1e-3
EPS0 = 1 - math.pi / 6


def ergun_gradient(eps, U):
    """Ergun's pressure gradient [Pa/m] at voidage eps and superficial velocity U."""
    return (150 * MU * (1 - eps) ** 2 * U / (eps ** 3 * D ** 2)
            + 1.75 * RHO * (1 - eps) * U * U / (eps ** 3 * D))


def u_mf():
    """Ergun's U_mf at the lattice voidage: the gradient equals the buoyant weight per volume."""
    w = (1 - EPS0) * (RHO_P - RHO) * V.G
    return V.bisect(lambda u: ergun_gradient(EPS0, u) - w, 0.0, 1.0)


def case_text(U, walled, extra, nbed=8, t_end=0.3):
    n, nz = 4, 2 * nbed             # cells of 2 d; the bed fills the lowest nbed layers
    h = 2 * D
    L, H = n * h, nz * h
    count = (2 * n) ** 2 * 2 * nbed
    return f"""
[run]
dt = 3.6e-5
end_time = {t_end}
gravity = [0.0, 0.0, -9.81]
[domain]
size = [{L}, {L}, {H}]
cells = [{n}, {n}, {nz}]
periodic = [{'false' if walled else 'true'}, {'false' if walled else 'true'}]
top_wall = true
[[particles]]
name = "p"
density = {RHO_P}
diameter = {D}
[contact.particle]
kn = 100.0
restitution = 0.5
friction = 0.3
[contact.wall]
kn = 100.0
restitution = 0.5
friction = 0.3
[[placement]]
method = "lattice"
count = {count}
region_lo = [0.0, 0.0, 0.0]
region_hi = [{L}, {L}, {nbed * h}]
spacing = 1.0
[fluid]
density = {RHO}
viscosity = {MU}
[fluid.inlet]
velocity = {U}
[fluid.boundary]
outlet_pressure = 0.0
[fluid.simple]
algorithm = "simplec"
[coupling]
drag = "ergun-wen-yu"
dtratio = 10
{extra}
[output]
diagnostics_every = 100
""", H, nbed * h, t_end


def profile(out, U, nbed):
    """The pressure drop face by face (cell centre to cell centre, minus rho g h) against
    Ergun at the bed's voidage, from the last frame's lateral means: interior faces, the last
    bed cell and the first clear ones."""
    import glob
    import h5py
    fr = sorted(glob.glob(os.path.join(out, "frames", "*.h5")))[-1]
    with h5py.File(fr, "r") as f:
        p = f["fluid/pressure"][:].astype(float).mean(axis=(1, 2))
        e = f["fluid/voidage"][:].astype(float).mean(axis=(1, 2))
    h = 2 * D
    cell = ergun_gradient(e[0], U) * h  # one bed cell's Ergun drop
    total = 0.0
    for k in range(len(p) - 1):
        dp = p[k] - p[k + 1] - RHO * V.G * h
        want = cell if k < nbed - 1 else (cell / 2 if k == nbed - 1 else 0.0)
        total += dp - want
        if nbed - 4 <= k <= nbed + 1:
            print(f"    face {k}/{k + 1}: {dp:.5g} Pa, Ergun {want:.5g} Pa, "
                  f"{100 * (dp - want) / cell:+.2f} % of a bed cell's Ergun")
    print(f"    sum over all faces: {total:+.4g} Pa = {100 * total / cell:+.2f} % of a bed cell's "
          f"Ergun = {100 * total / (nbed * cell):+.2f} % of the bed's")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--exe", default=os.path.join(V.ROOT, "build", "px-hpc"))
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--out", default="/tmp/packed_bed")
    ap.add_argument("--u", nargs="+", type=float, default=[0.02, 0.3, 0.9])
    ap.add_argument("--walls", nargs="+", default=["periodic", "walled"])
    ap.add_argument("--coupling", default="", help="extra lines for [coupling]")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--end-time", type=float, default=0.3,
                    help="run length [s]; the pressure drop is the mean over its second half")
    ap.add_argument("--bed-cells", type=int, default=8,
                    help="bed height in cells of 2 d (the column is twice as high)")
    ap.add_argument("--profile", action="store_true",
                    help="write a frame at the end and print the pressure drop face by face "
                         "against Ergun around the bed's top")
    a = ap.parse_args()
    umf = u_mf()
    print(f"Ergun U_mf at eps = {EPS0:.4f}: {umf:.5f} m/s")
    print("| sides | U / U_mf | Re_p | dp [Pa] | Ergun over the profile [Pa] | error | "
          "Ergun at the lattice eps [Pa] | error | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for sides in a.walls:
        for f in a.u:
            U = f * umf
            text, H, hbed, t_end = case_text(U, sides == "walled", a.coupling.replace("\\n", "\n"),
                                             a.bed_cells, a.end_time)
            out = os.path.join(a.out, f"{sides}_u{f:g}")
            os.makedirs(out, exist_ok=True)
            path = os.path.join(out, "case.toml")
            with open(path, "w") as fh:
                fh.write(text)
            # one frame at 95 % of the run (steady by then)
            sets = a.set + ([f"output.frames_every={int(0.95 * t_end / 3.6e-5)}"] if a.profile else [])
            info = V.run_case(a.exe, path, a.np, out, sets, a.mpiexec)
            fl = V.read_csv(os.path.join(out, "fluid_diagnostics.csv"))
            tail = [r for r in fl if r["time"] >= 0.5 * t_end]
            dp = statistics.mean(r["pressure_drop"] - RHO * V.G * H for r in tail)
            vl = V.read_csv(os.path.join(out, "voidage_layers.csv"))
            last = vl[-1]
            zs = sorted((float(k[1:]), last[k]) for k in last if k.startswith("z"))
            hz = zs[1][0] - zs[0][0]
            ref = sum(hz * ergun_gradient(e, U) for _, e in zs if e < 0.8)
            ref0 = hbed * ergun_gradient(EPS0, U)
            print(f"| {sides} | {f:g} | {RHO * U * D / MU:.3g} | {dp:.4g} | {ref:.4g} | "
                  f"{100 * (dp / ref - 1):+.2f} % | {ref0:.4g} | {100 * (dp / ref0 - 1):+.2f} % | "
                  f"{info['wall_s']:.0f} |", flush=True)
            if a.profile:
                profile(out, U, a.bed_cells)
    return 0


if __name__ == "__main__":
    sys.exit(main())
