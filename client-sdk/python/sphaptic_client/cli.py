"""`sphaptic-client`: hold a probe at a height and exchange poses for forces.

    sphaptic-client --instance lab --count 500 --z 0.04 [--iox2-prefix P]

does the handshake, then exchanges `--count` poses at about 1 kHz with the
probe held at (0, 0, `--z`) m, and prints a summary line with the last
force. Exits 0 if every pose was answered within its deadline, 1 if some
were not, 2 if it could not connect.
"""

import argparse
import math
import sys
import time

import iceoryx2 as iox2

from .client import Client, SphapticError
from .wire import InvalidName


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="sphaptic-client",
        description="Hold a probe at a height and exchange poses for forces with a sphaptic server.",
    )
    parser.add_argument("--instance", default="default", help="server instance (default: default)")
    parser.add_argument("--probe-id", type=int, default=0, help="probe to drive (default: 0)")
    parser.add_argument("--count", type=int, default=500, help="poses to exchange (default: 500)")
    parser.add_argument("--z", type=float, default=0.05, help="probe height (m, default: 0.05)")
    parser.add_argument(
        "--iox2-prefix",
        default=None,
        help="iceoryx2 file prefix; must match the server's --iox2-prefix (default: iceoryx2's)",
    )
    parser.add_argument(
        "--connect-timeout",
        type=float,
        default=2.0,
        help="seconds to wait for the server's handshake (default: 2)",
    )
    parser.add_argument(
        "--deadline", type=float, default=0.005, help="seconds to wait for each answer (default: 0.005)"
    )
    args = parser.parse_args(argv)
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    try:
        client = Client(
            args.instance,
            args.probe_id,
            iox2_prefix=args.iox2_prefix,
            connect_timeout=args.connect_timeout,
        )
    except (SphapticError, InvalidName) as e:
        print(f"sphaptic-client: {e}", file=sys.stderr)
        return 2
    answered, last, trips = 0, None, []
    try:
        for _ in range(args.count):
            answer = client.exchange((0.0, 0.0, args.z), deadline=args.deadline)
            if answer is not None:
                answered += 1
                last = answer
                trips.append(answer.round_trip_s * 1e6)
            time.sleep(0.001)
    except SphapticError as e:
        print(f"sphaptic-client: {e}", file=sys.stderr)
    finally:
        client.close()
    trips.sort()
    median = trips[len(trips) // 2] if trips else math.nan
    force = last.force if last else (math.nan,) * 3
    print(
        f"answered {answered}/{args.count}, median round trip {median:.1f} us, "
        f"last force {force[0]:.4f} {force[1]:.4f} {force[2]:.4f} N"
    )
    return 0 if answered == args.count else 1
