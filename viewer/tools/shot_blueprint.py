"""sphaptic-view's default blueprint (`sphaptic_view.scene.blueprint()`) with a fixed 3D camera,
for documentation screenshots. Since `live` and `convert` set the eye themselves from the walls'
bounding box (`scene.bounds_eye`, the same direction as the default --eye here), this is only
needed for another viewpoint, or for files written before that (Rerun's automatic eye frames
haptic_wcsph's tank from close above, the top and bottom cut off).

    python viewer/tools/shot_blueprint.py --rbl shot.rbl            # a blueprint file, then:
    viewer/tools/screenshot.sh run.rrd out.png 1280x800 shot.rbl
    python viewer/tools/shot_blueprint.py --connect rerun+http://127.0.0.1:9876/relay  # live

`--connect` sends it as the active blueprint of application `sphaptic` to a running viewer or
relay (start it after `sphaptic-view live --connect`, which sends the default blueprint).
Run it with the Python that has sphaptic_view and rerun-sdk (e.g. /work/venv-view/bin/python);
it falls back to the source next to this directory.
"""

import argparse
import os
import sys

import rerun as rr
import rerun.blueprint as rrb

try:
    from sphaptic_view import scene
except ImportError:  # run from a checkout
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    from sphaptic_view import scene


def vec(text):
    v = [float(x) for x in text.split(",")]
    if len(v) != 3:
        raise argparse.ArgumentTypeError("three comma-separated numbers")
    return v


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--rbl", help="write a blueprint file")
    out.add_argument("--connect", metavar="URL", help="send it to a running viewer / relay")
    # haptic_wcsph: tank x, y in [-0.04, 0.04], z in [0, 0.12], water up to z = 0.06
    p.add_argument("--eye", type=vec, default=[0.085, -0.13, 0.165], help="camera position (m)")
    p.add_argument("--target", type=vec, default=[0.0, 0.0, 0.035], help="look-at point (m)")
    a = p.parse_args()

    bp = scene.blueprint()
    view = next(v for v in bp.root_container.contents if isinstance(v, rrb.Spatial3DView))
    view.properties["EyeControls3D"] = rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=a.eye, look_target=a.target, eye_up=[0.0, 0.0, 1.0])
    if a.rbl:
        bp.save("sphaptic", a.rbl)
        print(f"wrote {a.rbl}", file=sys.stderr)
    else:
        rr.init("sphaptic", spawn=False)
        rr.connect_grpc(a.connect)
        rr.send_blueprint(bp, make_active=True, make_default=False)
        rr.get_global_data_recording().flush(timeout_sec=10.0)
        rr.disconnect()
        print(f"sent the blueprint to {a.connect}", file=sys.stderr)


if __name__ == "__main__":
    main()
