#!/usr/bin/env bash
# What the view and the recording cost the haptic loop and the solver,
# measured side by side in one sitting: the same server and scene served
# with the view off (--view-rate 0), with the view at 30 Hz and no viewer,
# with a live viewer attached (sphaptic-view live --save), and with
# --record DIR on top, in interleaved rounds; each measured by
# sphaptic-bench (server round trip beside a raw iceoryx2 round trip in the
# same run) while the server's status line gives the solver's real-time
# factor.
#
#   bench/view/view_cost.sh [SCENE] [SECONDS] [ROUNDS]
#
# Needs the release binaries (cargo build --release) and, for the viewer
# row, `sphaptic-view` on PATH or SPHAPTIC_VIEW=/path/to/sphaptic-view.
# Prints one markdown row per configuration (medians over the rounds).
set -euo pipefail
cd "$(dirname "$0")/../.."
scene=${1:-haptic_wcsph}
seconds=${2:-15}
rounds=${3:-2}
bin=target/release
view=${SPHAPTIC_VIEW:-sphaptic-view}
work=$(mktemp -d)
trap 'pkill -INT -f "instance viewcost" 2>/dev/null || true; rm -rf "$work"' EXIT

run_one() { # name, server flags, with viewer (0/1)
  local name=$1 flags=$2 viewer=$3 round=$4
  local prefix="vc${round}${name}_"
  $bin/sphaptic-server serve "$scene" --instance viewcost --iox2-prefix "$prefix" $flags \
    > "$work/$name.$round.server" 2>&1 &
  local server=$!
  sleep 1.5
  local vpid=""
  if [ "$viewer" = 1 ]; then
    "$view" live --instance viewcost --iox2-prefix "$prefix" --save "$work/$name.$round.rrd" \
      --duration $((seconds + 5)) > "$work/$name.$round.viewer" 2>&1 &
    vpid=$!
    sleep 2
  fi
  $bin/sphaptic-bench --instance viewcost --iox2-prefix "$prefix" --duration "$seconds" \
    --position 0,0,0.03 --json "$work/$name.$round.json" > /dev/null
  [ -n "$vpid" ] && kill -INT "$vpid" 2>/dev/null && wait "$vpid" 2>/dev/null || true
  kill -INT "$server"; wait "$server" || true
}

for round in $(seq 1 "$rounds"); do
  run_one off "--view-rate 0" 0 "$round"
  run_one view "" 0 "$round"
  run_one viewer "" 1 "$round"
  run_one record "--record $work/rec$round" 1 "$round"
done

python3 - "$work" "$rounds" <<'PY'
import json, re, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
print("| configuration | server p50 / p99 (µs) | raw p50 / p99 (µs) | p50 ratio | stale answers | solver RTF (median of status lines) | frames published / recorded |")
print("|---|---|---|---|---|---|---|")
names = {"off": "view off (`--view-rate 0`)", "view": "view on, no viewer", "viewer": "view on, `sphaptic-view live --save` attached", "record": "view on + viewer + `--record`"}
for name in ("off", "view", "viewer", "record"):
    rows = [json.load(open(f"{work}/{name}.{r}.json")) for r in range(1, rounds + 1)]
    med = lambda f: statistics.median(f(r) for r in rows)
    rtf, frames = [], []
    for r in range(1, rounds + 1):
        text = open(f"{work}/{name}.{r}.server").read()
        rtf += [float(x) for x in re.findall(r"RTF ([0-9.]+)", text)]
        m = re.search(r"view: (\d+) frames published.*recording: (\d+) frames written, (\d+) dropped", text)
        if m:
            frames.append(f"{m.group(1)} / {m.group(2)} ({m.group(3)} dropped)")
    print(f"| {names[name]} | {med(lambda r: r['round_trip_us']['p50']):.1f} / {med(lambda r: r['round_trip_us']['p99']):.0f} "
          f"| {med(lambda r: r['baseline_round_trip_us']['p50']):.1f} / {med(lambda r: r['baseline_round_trip_us']['p99']):.0f} "
          f"| {med(lambda r: r['ratio_p50']):.2f} | {med(lambda r: r['stale']):.0f} "
          f"| {statistics.median(rtf) if rtf else float('nan'):.2f} | {'; '.join(frames)} |")
PY
