#!/bin/bash
# Screenshot of sphaptic-view's Rerun output in the Rerun web viewer, in headless Chromium.
#
# usage: viewer/tools/screenshot.sh SOURCE OUT.png [WxH=1280x800] [more files for rerun, e.g. layout.rbl ...]
#   SOURCE  FILE.rrd                    e.g. of `sphaptic-view live --save` or `sphaptic-view convert`:
#                                       compacted with `rerun rrd optimize` into a temporary file (the
#                                       web viewer ingests sphaptic-view's thousands of small chunks at
#                                       only ~20 kB/s on SwiftShader; OPTIMIZE=0 skips it) and served by
#                                       `rerun --serve-web` on free local ports; the shot is taken once
#                                       the picture stops changing
#           rerun+http://HOST:PORT/relay  a live gRPC stream, e.g. of a `rerun --serve-web --port PORT`
#                                       that `sphaptic-view live --connect rerun+http://HOST:PORT/relay`
#                                       logs to (or of `sphaptic-view live --web`): the web viewer page
#                                       comes from a local `rerun --serve-web` and connects to it; the
#                                       shot is taken HOLD seconds (default 20) after the viewer is up;
#                                       more files (a blueprint .rbl) come from the local relay
#           http://HOST:PORT/?url=...   a web viewer page (`?renderer=webgl` is added); as a live stream
#
# Needs: Debian's chromium (apt-get install chromium; or CHROMIUM=/path/to/chrome), node >= 20,
# `npm ci` (or `npm install`) once in this directory (playwright-core, pinned in package.json;
# node_modules is not committed), and the rerun CLI of the rerun-sdk that sphaptic-view uses
# (RERUN=/path/to/venv/bin/rerun; default `rerun` on PATH).
# The viewer runs on SwiftShader (software WebGL: `?renderer=webgl`; WebGPU crashes on SwiftShader),
# so it is slow: on 2 (busy) cores a small .rrd takes ~50 s, a 60 s `live --save` recording of
# haptic_wcsph (1,600 frames, 11 MB) ~2 min: the page is up in ~15 s, then it is polled (each
# poll renders a full frame, 2-20 s) until 2 polls are identical; MAX_WAIT=180 s caps it.
# A live stream works, but the page falls behind it (30 Hz or even 10 Hz view frames: 1-2 s of
# sim time shown after 60 s); for a picture of a stir, `live --save` and shoot the .rrd instead.
# The viewer shows a file at its last time; UNTIL=S (a FILE.rrd only) first cuts the recording at
# S seconds of sim_time (`rerun rrd split --timeline sim_time`, blueprints and static data kept), to
# show an earlier instant (KEYS cannot move the time cursor: the arrow keys move the 3D camera).
# env: RERUN, CHROMIUM, HOLD (live: seconds after the viewer is up), MAX_WAIT, KEYS (see webshot.js),
#      UNTIL, VERBOSE=1, TIMING=1
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
if [ $# -lt 2 ]; then sed -n '2,/^set -e/p' "$0" | sed '$d' >&2; exit 64; fi
SRC="$1"; OUT="$(realpath -m "$2")"; SIZE="${3:-1280x800}"; shift $(( $# >= 3 ? 3 : 2 ))
RERUN="${RERUN:-$(command -v rerun || true)}"
[ -d "$HERE/node_modules/playwright-core" ] || { echo "screenshot.sh: run 'npm ci' in $HERE first" >&2; exit 1; }
command -v node >/dev/null || { echo "screenshot.sh: needs node (>= 20)" >&2; exit 1; }

urlencode() { python3 -c 'import sys, urllib.parse; print(urllib.parse.quote(sys.argv[1], safe=""))' "$1"; }
RPID=""; LOG=""; TMPRRD=""; TMPDIR_SPLIT=""
cleanup() {
  # the venv's `rerun` is a Python wrapper that runs the real binary as a child: end its whole group
  if [ -n "$RPID" ]; then kill -- -"$RPID" 2>/dev/null || true; wait "$RPID" 2>/dev/null || true; fi
  [ -n "$LOG" ] && rm -f "$LOG"
  [ -n "$TMPRRD" ] && rm -f "$TMPRRD"
  [ -n "$TMPDIR_SPLIT" ] && rm -rf "$TMPDIR_SPLIT"
  return 0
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
    # more files (e.g. a blueprint .rbl): the page also opens the local relay that holds them
    [ $# -gt 0 ] && URL="$URL&url=$(urlencode "rerun+http://127.0.0.1:$GRPC/relay")"
    export HOLD="${HOLD:-20}" ;;
  http://*|https://*)
    case "$SRC" in *\?*) URL="$SRC&renderer=webgl" ;; *) URL="$SRC?renderer=webgl" ;; esac
    export HOLD="${HOLD:-20}" ;;
  *)
    [ -f "$SRC" ] || { echo "screenshot.sh: no such file: $SRC" >&2; exit 1; }
    RRD="$(realpath "$SRC")"
    if [ -n "${UNTIL:-}" ]; then
      [ -n "$RERUN" ] || { echo "screenshot.sh: no rerun CLI (set RERUN=/path/to/venv/bin/rerun)" >&2; exit 1; }
      TMPDIR_SPLIT="$(mktemp -d "${TMPDIR:-/tmp}/screenshot-split.XXXXXX")"
      NANOS="$(python3 -c 'import sys; print(round(float(sys.argv[1]) * 1e9))' "$UNTIL")"
      "$RERUN" rrd split -o "$TMPDIR_SPLIT" --timeline "${TIMELINE:-sim_time}" -t "$NANOS" "$RRD" 2>/dev/null \
        || { echo "screenshot.sh: rerun rrd split failed" >&2; exit 1; }
      # the parts are named <stem>_<from>__<to>.rrd (e.g. 985_434185ms, 11_134s): the first part is
      # the one whose <to> is the other's <from>
      RRD="$(python3 -c 'import os, sys
stem = os.path.basename(sys.argv[1])[:-4] + "_"
parts = {p: os.path.basename(p)[len(stem):-4].split("__") for p in sys.argv[2:]}
starts = {ft[0] for ft in parts.values()}
print(next(p for p, ft in parts.items() if len(ft) == 2 and ft[1] in starts))' "$RRD" "$TMPDIR_SPLIT"/*.rrd)"
    fi
    if [ "${OPTIMIZE:-1}" != 0 ]; then
      [ -n "$RERUN" ] || { echo "screenshot.sh: no rerun CLI (set RERUN=/path/to/venv/bin/rerun)" >&2; exit 1; }
      TMPRRD="$(mktemp "${TMPDIR:-/tmp}/screenshot.XXXXXX.rrd")"
      "$RERUN" rrd optimize "$RRD" -o "$TMPRRD" 2>/dev/null || { echo "screenshot.sh: rerun rrd optimize failed" >&2; exit 1; }
      RRD="$TMPRRD"
    fi
    serve_web "$RRD" "$@"
    URL="http://127.0.0.1:$HTTP/?renderer=webgl&url=$(urlencode "rerun+http://127.0.0.1:$GRPC/relay")" ;;
esac
[ -n "${VERBOSE:-}" ] && echo "screenshot.sh: $URL" >&2
NODE_PATH="$HERE/node_modules" node "$HERE/webshot.js" "$URL" "$OUT" "${MAX_WAIT:-180}" "$SIZE"
