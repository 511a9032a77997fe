#!/usr/bin/python3
"""Homogeneous expansion from the inlet across Archimedes numbers (issue 16, item 3, the bed
part): the bed of validation 6b (cases/verification/homogeneous-bed.toml: 1100 spheres of
2.5 mm, 1300 kg/m^3, a 3 d x 3 d column of 1.5 d cells) with the viscosity set for each
Archimedes number Ar = d^3 rho_f (rho_p - rho_f) g / mu^2, the inlet velocity at which the
law's homogeneous equilibrium has eps = 0.70, laterally periodic or walled. From the fluid
voidage of the bed's middle half over the second half of the run (jobs/validate.py's
core_voidage) it reports:
  - eps - eps_law: against the law's own homogeneous voidage at U (issue target 0.01);
  - eps - eps_RZ: against Richardson-Zaki, U = u_i eps^n, n of Garside & Al-Dibouni at Re_t and
    the wall term log10 u_i = log10 u_t - d / D where there are walls (target 0.02).

usage: jobs/expanding_beds.py [--exe build/px-hpc] [--out DIR] [--np 1]
           [--laws di-felice beetstra] [--ar 1e2 1e4 1e6] [--sides periodic walled]
           [--end-time T] [--wall-hindrance] [--start-eps EPS] [--set key=value ...]

--wall-hindrance runs the walled beds with coupling.wall_hindrance = "richardson-zaki"; their
eps_law is then the law's equilibrium with its drag times the factor f = F(u_t) / F(u_i), u_i =
u_t 10^(-d/D), computed here independently of px-hpc.

--start-eps places the lattice at the spacing whose voidage is nearest to EPS (instead of the
case's 1.15 d, eps ~ 0.72): a bed that must expand far from a denser start rises slowly in the
walled 9 d column (still rising after 6 s at Ar = 1e4 with the wall term); one that starts
looser settles from above, so the two starts bracket the steady voidage.

The run lasts max(2.4 s, H0 / U) unless --end-time is given: the bed settles from its loose
lattice (H0 = 0.065 m) by kinematic waves that travel at about U, so the viscous beds (Ar = 1e2,
U = 5-8 mm/s) need 8-14 s; their 2.4 s runs differ from the settled ones by up to 0.015.
"""
import argparse
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import validate as V  # noqa: E402

CASE = os.path.join(HERE, "..", "cases", "verification", "homogeneous-bed.toml")
D, RHO_P, RHO_F = 2.5e-3, 1300.0, 1000.0  # as the case file
LX = LY = 0.0225
H0 = 0.065  # height of the loose lattice the bed starts from [m]


def wall_factor(law, mu):
    """Richardson & Zaki's wall term as a drag factor: F(u_t) / F(u_i) at eps = 1, u_i = u_t
    10^(-d/D), D the hydraulic diameter of the walled LX x LY column."""
    ut = V.terminal_velocity(law, D, RHO_P, RHO_F, mu)
    ui = ut * 10 ** (-D / V.hydraulic_diameter(LX, LY))
    return V.LAWS[law](1.0, ut, D, RHO_F, mu) * ut / (V.LAWS[law](1.0, ui, D, RHO_F, mu) * ui)


def lattice_spacing(eps, count=1100):
    """The lattice spacing [d] in [1.0, 2.0] whose filled layers have the voidage nearest eps:
    floor(LX / a)^2 sites a layer, ceil(count / sites) layers of height a."""
    vs = count * math.pi / 6 * D ** 3

    def voidage(s):
        n = int(LX / (s * D))
        return 1 - vs / (LX * LY * math.ceil(count / (n * n)) * s * D)

    return min((1.0 + 0.001 * k for k in range(1001)), key=lambda s: abs(voidage(s) - eps))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--exe", default=os.path.join(HERE, "..", "build", "px-hpc"))
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--out", default="expanding-beds")
    ap.add_argument("--laws", nargs="+", default=["di-felice", "beetstra"])
    ap.add_argument("--ar", nargs="+", type=float, default=[1e2, 1e4, 1e6])
    ap.add_argument("--sides", nargs="+", default=["periodic", "walled"])
    ap.add_argument("--end-time", type=float, default=None,
                    help="run length [s] (default max(2.4, H0 / U))")
    ap.add_argument("--eps", type=float, default=0.70, help="the law's voidage at the inlet U")
    ap.add_argument("--wall-hindrance", action="store_true",
                    help='walled beds with coupling.wall_hindrance = "richardson-zaki"')
    ap.add_argument("--start-eps", type=float, default=None,
                    help="start the lattice at the spacing whose voidage is nearest this")
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    print("| law | Ar | sides | U [m/s] | eps | eps - eps_law | n | eps - eps_RZ | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for law in a.laws:
        for ar in a.ar:
            mu = math.sqrt(D ** 3 * RHO_F * (RHO_P - RHO_F) * V.G / ar)
            # homogeneous equilibrium at eps: slip = the law's terminal slip at eps, U = eps slip
            U = a.eps * V.terminal_velocity(law, D, RHO_P, RHO_F, mu, a.eps)
            end = a.end_time if a.end_time else max(2.4, H0 / U)
            for sides in a.sides:
                walled = sides == "walled"
                out = os.path.join(a.out, f"{law}-Ar{ar:.0e}-{sides}")
                # the viscous beds relax slowly: dt stays the case's (contacts set it)
                sets = [f"fluid.viscosity={mu!r}", f"fluid.inlet.velocity={U!r}",
                        f'coupling.drag="{law}"', f"run.end_time={end!r}",
                        f"domain.periodic=[{str(not walled).lower()}, {str(not walled).lower()}]"]
                f = 1.0
                if walled and a.wall_hindrance:
                    sets.append('coupling.wall_hindrance="richardson-zaki"')
                    f = wall_factor(law, mu)
                e_law = V.homogeneous_voidage(law, U, D, RHO_P, RHO_F, mu, f)
                if a.start_eps:
                    sp = lattice_spacing(a.start_eps)
                    sets += [f"placement.0.spacing={sp!r}",
                             f"placement.0.region_hi=[{LX!r}, {LY!r}, 0.14]"]
                info = V.run_case(a.exe, CASE, a.np, out, sets + a.set, a.mpiexec)
                dg = V.read_csv(os.path.join(out, "diagnostics.csv"))
                dtail = [r for r in dg if r["time_s"] >= 0.5 * end]
                height = sum(r["bed_height_m"] for r in dtail) / len(dtail)
                vl = V.read_csv(os.path.join(out, "voidage_layers.csv"))
                eps, _ = V.core_voidage(vl, height, 0.5 * end, end)
                ut = V.standard_terminal_velocity(D, RHO_P, RHO_F, mu)
                if walled:
                    e_rz, n, _, _ = V.richardson_zaki(U, ut, D, RHO_F, mu, LX, LY)
                else:
                    n = V.garside_al_dibouni_n(RHO_F * ut * D / mu)
                    e_rz = (U / ut) ** (1 / n)
                print(f"| {law} | {ar:.0e} | {sides} | {U:.4g} | {eps:.4f} | {eps - e_law:+.4f} | "
                      f"{n:.3f} | {eps - e_rz:+.4f} | {info['wall_s']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
