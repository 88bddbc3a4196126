"""`sphaptic-view`: the live 3D viewer and recording converter of sphaptic."""

import argparse
import sys


def _radius(text):
    if text == "auto":
        return None
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError("the radius must be > 0 or 'auto'")
    return value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sphaptic-view", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def common(q):
        q.add_argument("--color", choices=("pressure", "speed"), default="pressure",
                       help="what colours the fluid (viridis; default pressure)")
        q.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                       help="fixed colour range (Pa or m/s); default automatic (10th-90th "
                            "percentile, smoothed over frames)")
        q.add_argument("--radius", type=_radius, default=None,
                       help="fluid point radius in m, or 'auto' (the default: 0.25 x the median "
                            "nearest-neighbour spacing of the first frame)")
        q.add_argument("--force-scale", type=float, default=0.1,
                       help="length of the force arrows, m per N (default 0.1)")

    live = sub.add_parser("live", help="view a running server (iceoryx2 view services)")
    live.add_argument("--instance", required=True, help="the server's instance name")
    live.add_argument("--iox2-prefix", default=None,
                      help="iceoryx2 file prefix (as the server's --iox2-prefix)")
    live.add_argument("--max-points", type=int, default=0,
                      help="log at most N fluid points per frame (every k-th; 0: all)")
    live.add_argument("--duration", type=float, default=0.0,
                      help="stop after S seconds (0: until Ctrl-C)")
    live.add_argument("--poll-hz", type=float, default=60.0,
                      help="how often the services are polled (default 60 Hz)")
    common(live)
    sink = live.add_mutually_exclusive_group()
    sink.add_argument("--save", metavar="FILE.rrd", help="write an .rrd file")
    sink.add_argument("--connect", metavar="URL", nargs="?", const="rerun+http://127.0.0.1:9876/relay",
                      help="log to a running Rerun viewer (default URL %(const)s)")
    sink.add_argument("--spawn", action="store_true",
                      help="spawn a Rerun viewer and log to it (the default)")
    sink.add_argument("--web", action="store_true", help="serve a web viewer (see --web-port)")
    live.add_argument("--web-port", type=int, default=9090, help="HTTP port of --web (default 9090)")

    conv = sub.add_parser("convert", help="turn a recording directory (ParaView series) into .rrd")
    conv.add_argument("dir", help="the recording directory (with <name>.pvd and frames.csv)")
    conv.add_argument("--out", metavar="FILE.rrd", help="output (default DIR/<name>.rrd)")
    common(conv)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.command == "live":
        from . import live

        return live.run(args)
    from . import convert

    return convert.run(args)


if __name__ == "__main__":
    sys.exit(main())
