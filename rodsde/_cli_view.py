"""The `rodsde animate` and `rodsde export` commands: seeing a results file."""

import argparse
import os


def _size(text):
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, got {text!r}") from None
    if width < 160 or height < 120:
        raise argparse.ArgumentTypeError(f"must be at least 160x120 pixels, got {text!r}")
    return width, height


def _beside(results: str, name: str) -> str:
    return os.path.join(os.path.dirname(os.path.abspath(results)), name)


def add_parsers(sub, positive, positive_int, finite) -> None:
    """The subcommands `animate` and `export` on the `rodsde` parser's subparsers; the
    argument types are the main parser's."""
    from ._view import VIEWS

    anim = sub.add_parser(
        "animate",
        help="a movie of a results file (MP4 where ffmpeg is present, else GIF)",
        description="Write a movie of RESULTS: the rod in 3-D with its material frame as a "
        "ribbon coloured by the twist density, the rotation axis, the time in tau0 and "
        "in 1/omega_c, and R/L, chi and M against time with a moving cursor. An MP4 "
        "needs ffmpeg (on the PATH, or from the imageio-ffmpeg package); without it a "
        "GIF is written instead, and the command says so.",
    )
    anim.add_argument("results", metavar="RESULTS", help="a results file (rodsde run)")
    anim.add_argument(
        "--out",
        default=None,
        metavar="PATH",
        help="the movie, ending in .mp4 or .gif (default movie.mp4 beside RESULTS)",
    )
    anim.add_argument(
        "--view",
        choices=VIEWS,
        default="lab",
        help="lab frame, or turning with the free end at chi, where the overwhirled "
        "state stands still (default lab)",
    )
    anim.add_argument(
        "--fps", type=positive, default=20.0, help="frames per second, <= 120 (default 20)"
    )
    anim.add_argument(
        "--every",
        type=positive_int,
        default=1,
        metavar="K",
        help="show every K-th saved frame (default 1)",
    )
    anim.add_argument(
        "--size",
        type=_size,
        default="720x400",
        metavar="WxH",
        help="width x height in pixels, even for an MP4 (default 720x400)",
    )
    anim.add_argument(
        "--elevation", type=finite, default=20.0, metavar="DEG", help="camera (default 20)"
    )
    anim.add_argument(
        "--azimuth",
        type=finite,
        default=35.0,
        metavar="DEG",
        help="camera, towards +x; 0 0 looks down -z (default 35)",
    )
    anim.add_argument(
        "--no-ribbon", action="store_true", help="beads only, without the material frame"
    )
    anim.add_argument("--quiet", action="store_true", help="no summary line")

    export = sub.add_parser(
        "export",
        help="a results file as VTK files for ParaView, OVITO or VisIt",
        description="Write the trajectory in RESULTS as one VTK file per saved frame "
        "(beads as points with their radius and twist density, bonds as lines with their "
        "twist angles, twist density and material frame d1, d2, tangent) and a ParaView "
        "collection PATH.pvd that gives each its time.",
    )
    export.add_argument("results", metavar="RESULTS", help="a results file (rodsde run)")
    export.add_argument(
        "--out",
        default=None,
        metavar="PATH",
        help="the collection file, ending in .pvd (default trajectory.pvd beside RESULTS)",
    )
    export.add_argument(
        "--format",
        choices=("vtu", "vtk"),
        default="vtu",
        help="VTK XML (.vtu) or legacy VTK (.vtk) frames (default vtu)",
    )
    export.add_argument(
        "--every",
        type=positive_int,
        default=1,
        metavar="K",
        help="export every K-th saved frame (default 1)",
    )
    export.add_argument("--quiet", action="store_true", help="no summary line")


def animate_command(args) -> int:
    import rodsde as rs

    movie = rs.animate(
        args.results,
        args.out or _beside(args.results, "movie.mp4"),
        view=args.view,
        fps=args.fps,
        every=args.every,
        size=args.size,
        elevation=args.elevation,
        azimuth=args.azimuth,
        ribbon=not args.no_ribbon,
    )
    if not args.quiet:
        print(movie.describe())
    return 0


def export_command(args) -> int:
    import rodsde as rs

    written = rs.export_trajectory(
        args.results,
        args.out or _beside(args.results, "trajectory.pvd"),
        format=args.format,
        every=args.every,
    )
    if not args.quiet:
        print(f"wrote {written[0]} and {len(written) - 1} .{args.format} frames beside it")
    return 0
