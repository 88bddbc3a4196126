#!/bin/bash
# Screenshot of sphaptic-view's Rerun output in the Rerun web viewer, in headless Chromium.
#
# usage: viewer/tools/screenshot.sh SOURCE OUT.png [WxH=1280x800] [more files for rerun, e.g. layout.rbl ...]
#   SOURCE  FILE.rrd                    e.g. of `sphaptic-view live --save` or `sphaptic-view convert`:
#                                       served by `rerun --serve-web` on free local ports; the shot is
#                                       taken once the picture stops changing
#           rerun+http://HOST:PORT/relay  a live gRPC stream, e.g. of a `rerun --serve-web --port PORT`
#                                       that `sphaptic-view live --connect rerun+http://HOST:PORT/relay`
#                                       logs to (or of `sphaptic-view live --web`): the web viewer page
#                                       comes from a local `rerun --serve-web` and connects to it; the
#                                       shot is taken HOLD seconds (default 20) after the viewer is up
#           http://HOST:PORT/?url=...   a web viewer page (`?renderer=webgl` is added); as a live stream
#
# Needs: Debian's chromium (apt-get install chromium; or CHROMIUM=/path/to/chrome), node >= 20,
# `npm ci` (or `npm install`) once in this directory (playwright-core, pinned in package.json;
# node_modules is not committed), and the rerun CLI of the rerun-sdk that sphaptic-view uses
# (RERUN=/path/to/venv/bin/rerun; default `rerun` on PATH).
# The viewer runs on SwiftShader (software WebGL: `?renderer=webgl`; WebGPU crashes on SwiftShader),
# so one screenshot takes about 60 s of CPU on 2 cores (.rrd: the viewer loads in ~20 s, then the
# page is polled every 2 s until 2 polls are identical; MAX_WAIT=180 s caps it).
# env: RERUN, CHROMIUM, HOLD (live: seconds after the viewer is up), MAX_WAIT, VERBOSE=1, TIMING=1
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
if [ $# -lt 2 ]; then sed -n '2,25p' "$0" >&2; exit 64; fi
SRC="$1"; OUT="$(realpath -m "$2")"; SIZE="${3:-1280x800}"; shift $(( $# >= 3 ? 3 : 2 ))
RERUN="${RERUN:-$(command -v rerun || true)}"
[ -d "$HERE/node_modules/playwright-core" ] || { echo "screenshot.sh: run 'npm ci' in $HERE first" >&2; exit 1; }
command -v node >/dev/null || { echo "screenshot.sh: needs node (>= 20)" >&2; exit 1; }

urlencode() { python3 -c 'import sys, urllib.parse; print(urllib.parse.quote(sys.argv[1], safe=""))' "$1"; }
RPID=""; LOG=""
cleanup() {
  # the venv's `rerun` is a Python wrapper that runs the real binary as a child: end its whole group
  if [ -n "$RPID" ]; then kill -- -"$RPID" 2>/dev/null || true; wait "$RPID" 2>/dev/null || true; fi
  [ -n "$LOG" ] && rm -f "$LOG"
}
trap cleanup EXIT

# serve_web [FILES...]: a local `rerun --serve-web` on two free ports; sets GRPC and HTTP
serve_web() {
  [ -n "$RERUN" ] || { echo "screenshot.sh: no rerun CLI (set RERUN=/path/to/venv/bin/rerun)" >&2; exit 1; }
  read -r GRPC HTTP < <(python3 -c 'import socket
ss = [socket.socket() for _ in range(2)]
[s.bind(("127.0.0.1", 0)) for s in ss]
print(*[s.getsockname()[1] for s in ss])')
  LOG="$(mktemp "${TMPDIR:-/tmp}/screenshot-rerun.XXXXXX.log")"
  setsid "$RERUN" --serve-web --port "$GRPC" --web-viewer-port "$HTTP" "$@" >"$LOG" 2>&1 &
  RPID=$!
  for _ in $(seq 100); do  # wait up to 20 s for the web server
    curl -s -o /dev/null "http://127.0.0.1:$HTTP/" && return 0
    kill -0 "$RPID" 2>/dev/null || { cat "$LOG" >&2; exit 1; }
    sleep 0.2
  done
  echo "screenshot.sh: rerun's web server did not come up" >&2; cat "$LOG" >&2; exit 1
}

case "$SRC" in
  rerun+http://*|rerun+https://*|rerun://*)
    serve_web "$@"
    URL="http://127.0.0.1:$HTTP/?renderer=webgl&url=$(urlencode "$SRC")"
    export HOLD="${HOLD:-20}" ;;
  http://*|https://*)
    case "$SRC" in *\?*) URL="$SRC&renderer=webgl" ;; *) URL="$SRC?renderer=webgl" ;; esac
    export HOLD="${HOLD:-20}" ;;
  *)
    [ -f "$SRC" ] || { echo "screenshot.sh: no such file: $SRC" >&2; exit 1; }
    serve_web "$(realpath "$SRC")" "$@"
    URL="http://127.0.0.1:$HTTP/?renderer=webgl&url=$(urlencode "rerun+http://127.0.0.1:$GRPC/relay")" ;;
esac
[ -n "${VERBOSE:-}" ] && echo "screenshot.sh: $URL" >&2
NODE_PATH="$HERE/node_modules" node "$HERE/webshot.js" "$URL" "$OUT" "${MAX_WAIT:-180}" "$SIZE"
