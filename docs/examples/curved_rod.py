"""An intrinsically curved rod spun at its base, for the gallery.

The rod (N = 30, L_p/L = 1000, C/A = 2, Rotne-Prager, clamped base) has an intrinsic
curvature in its material frame such that its stress-free shape is a circular arc of
bending angle ALPHA; it starts in that shape, untwisted, and is driven at OMEGA_RATIO
omega_c (eq. 6) for TURNS turns of the drive. Its curvature is carried by the material
frame: driven slowly (the default, 0.002 omega_c) the whole arc turns round the axis like a
crank, bent back by the drag; driven near omega_c (--omega-ratio 0.8) the arc cannot
follow, and it rocks to and fro once per turn while the frame turns through it. Zero
temperature, in the lab frame (a rod with intrinsic curvature has no turning frame).
Writes DIR/results.nc, DIR/figure.png and DIR/movie.mp4 (a GIF where ffmpeg is absent):

    python docs/examples/curved_rod.py --out DIR
"""

import argparse
import math
import os
import time

import jax

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="rodsde-curved", metavar="DIR")
    parser.add_argument("--alpha", type=float, default=1.5, help="rad (default 1.5)")
    parser.add_argument("--omega-ratio", type=float, default=0.002, help="(default 0.002)")
    parser.add_argument("--turns", type=float, default=1.5, help="drive turns (default 1.5)")
    args = parser.parse_args(argv)

    n = 30
    params = rs.ReducedParameters.from_omega_ratio(n, 1e3, args.omega_ratio)
    # rodsde.arc turns the tangent by alpha / (N - 1) at each interior bead towards +y,
    # a curvature binormal 2 sin(alpha / (2 (N - 1))) along d2 of the untwisted frame.
    kappa = 2 * math.sin(args.alpha / (2 * (n - 1)))
    rod = rs.Rod.from_reduced(params, intrinsic_strain=(0.0, kappa, 0.0))
    y0 = rs.arc(rod, args.alpha)
    t_end = args.turns * 2 * math.pi / params.omega
    config = rs.RunConfig(t_end=t_end, chunks=10, saves_per_chunk=6, turn_when=None)
    os.makedirs(args.out, exist_ok=True)
    attrs = dict(reduced=params.as_dict(), intrinsic_strain=[0.0, kappa, 0.0], alpha=args.alpha)
    wall = time.perf_counter()
    ds = rs.simulate(rod, y0, config, os.path.join(args.out, "results.nc"), attrs=attrs)
    print(f"simulated {t_end:.4g} tau0 in {time.perf_counter() - wall:.0f} s")
    rs.plot_run(ds, os.path.join(args.out, "figure.png"), omega_c=params.omega_c_theory)
    print(rs.animate(ds, os.path.join(args.out, "movie.mp4")).describe())


if __name__ == "__main__":
    main()
