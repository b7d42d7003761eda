#!/usr/bin/env bash
# HIL scenario "symmetric pitch doublet, rigid vs aeroelastic" (tools/controller), one command:
#
#   tools/hil_doublet.sh            # debug build (default)
#   PROFILE=release tools/hil_doublet.sh
#   CONFIG=tools/controller/hil_turbulence.toml REPORT=target/hil_turbulence_report tools/hil_doublet.sh
#                                   # the same closed loop through seeded moderate Dryden turbulence
#
# 1. builds `aeroplant`, `aeroplant-controller` and the `hil_report` tool;
# 2. assembles the male-uav case twice: flight dynamics (rigid, quasi-steady) -> fd.json and
#    aeroelastic with 6 elastic modes -> ae6.json;
# 3. for each model and each transport (zenoh, iceoryx2): starts `aeroplant run` in lockstep with
#    only that transport (plant configuration tools/controller/hil_plant.toml, the plant's own
#    CSV recording on), flies the doublet with `aeroplant-controller` (recording every state
#    and command), stops the daemon;
# 4. writes tools/reports/hil_doublet/README.md and its PNGs (`hil_report`, which also runs the
#    offline closed loop and compares every recording with it bit for bit).
#
# Recordings go to $RUNS (default target/hil_doublet). Exit status is non-zero if any step fails.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PROFILE="${PROFILE:-debug}"
RUNS="${RUNS:-$ROOT/target/hil_doublet}"
PORT="${PORT:-17547}"
CASE="$ROOT/config/cases/male-uav"
CONFIG="$(realpath "${CONFIG:-$ROOT/tools/controller/hil_plant.toml}")"
REPORT="${REPORT:-$ROOT/tools/reports/hil_doublet}"
mkdir -p "$RUNS"

cargo_flags=()
[[ "$PROFILE" == "release" ]] && cargo_flags+=(--release)
BIN="$ROOT/target/$PROFILE"

echo "== build ($PROFILE)"
cargo build "${cargo_flags[@]}" -p aeroplant --bin aeroplant
cargo build "${cargo_flags[@]}" -p aeroplant-controller --bin aeroplant-controller
cargo build "${cargo_flags[@]}" -p aeroplant-controller --features design --bin hil_report

echo "== assemble"
"$BIN/aeroplant" assemble "$CASE" --scenario flight-dynamics -o "$RUNS/fd.json"
"$BIN/aeroplant" assemble "$CASE" --scenario aeroelastic --elastic 6 -o "$RUNS/ae6.json"

DAEMON_PID=""
cleanup() {
    if [[ -n "$DAEMON_PID" ]] && kill -0 "$DAEMON_PID" 2>/dev/null; then
        kill -TERM "$DAEMON_PID" 2>/dev/null || true
        wait "$DAEMON_PID" 2>/dev/null || true
    fi
}
trap cleanup EXIT

run_one() {
    local model="$1" transport="$2"
    local id="hil-${model}-${transport}-$$"
    local prefix="iox2hil$$${model}_"
    local log="$RUNS/${model}_${transport}_daemon.log"
    local only=()
    if [[ "$transport" == zenoh ]]; then
        only=(--zenoh-listen "tcp/127.0.0.1:$PORT" --no-iceoryx2)
    else
        only=(--no-zenoh --iox2-prefix "$prefix")
    fi
    echo "== $model over $transport (lockstep)"
    "$BIN/aeroplant" run --config "$CONFIG" --model "$RUNS/$model.json" --mode lockstep --plant-id "$id" \
        "${only[@]}" --csv "$RUNS/${model}_${transport}_plant.csv" >"$log" 2>&1 &
    DAEMON_PID=$!
    for _ in $(seq 1 300); do
        grep -q "aeroplant: ready" "$log" && break
        kill -0 "$DAEMON_PID" 2>/dev/null || { cat "$log"; echo "daemon exited early" >&2; exit 1; }
        sleep 0.1
    done
    grep -q "aeroplant: ready" "$log" || { cat "$log"; echo "daemon not ready" >&2; exit 1; }
    sed -n 's/^aeroplant: ready/   daemon ready/p' "$log"
    local client=(--plant-id "$id" --transport "$transport" --mode lockstep --record "$RUNS/${model}_${transport}.csv")
    if [[ "$transport" == zenoh ]]; then
        client+=(--connect "tcp/127.0.0.1:$PORT")
    else
        client+=(--iox2-prefix "$prefix")
    fi
    "$BIN/aeroplant-controller" "${client[@]}"
    kill -INT "$DAEMON_PID"
    wait "$DAEMON_PID" || { cat "$log"; echo "daemon failed" >&2; exit 1; }
    DAEMON_PID=""
}

for model in fd ae6; do
    for transport in zenoh iceoryx2; do
        run_one "$model" "$transport"
    done
done

echo "== report"
"$BIN/hil_report" --runs "$RUNS" --plant-config "$CONFIG" --out "$REPORT"
