#!/usr/bin/env bash
# Regenerates tools/reports/gyro_psd: PX4's gyro (HIL_SENSOR, through `aeroplant px4` and the mock
# PX4) in seeded moderate Dryden turbulence with the bundled aeroelastic model, the rigid
# flight-dynamics model and an aeroelastic model with E01 alone, then the Welch PSD report
# (gyro_psd_report).
#
#   tools/reports/gyro_psd/run.sh            # from anywhere; builds what it needs
#
# Environment: CARGO_TARGET_DIR (as cargo), WORK (scratch directory, else a fresh temporary one),
# TURB_SEED (turbulence seed, 21), SENSOR_SEED (bridge noise seed, 1), DURATION_S (120),
# BUILD=0 (use the release binaries already built).
# Loopback only; every run has its own iceoryx2 prefix, plant id and free ports; the daemons
# are stopped with SIGINT.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
cd "$ROOT"
OUT="$ROOT/tools/reports/gyro_psd"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET/release/aeroplant"
REPORT="$TARGET/release/gyro_psd_report"
PY="$ROOT/tools/python/.venv/bin/python"
TURB_SEED="${TURB_SEED:-21}"
SENSOR_SEED="${SENSOR_SEED:-1}"
DURATION_S="${DURATION_S:-120}"
THETA0=0.03490658503988659 # the bundled case's trim pitch attitude (2 deg)
WORK="${WORK:-$(mktemp -d)}"
mkdir -p "$WORK"
: >"$WORK/commands.txt"

if [ "${BUILD:-1}" != 0 ]; then
    nice -n 15 cargo build --release -p aeroplant --bin aeroplant
    nice -n 15 cargo build --release -p aeroplant-controller --features design --bin gyro_psd_report
fi

PIDS=()
cleanup() {
    for p in "${PIDS[@]}"; do
        kill -INT "$p" 2>/dev/null || true
    done
}
trap cleanup EXIT

free_port() {
    "$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# Record a command for the README (scratch paths and per-run names made symbolic), then run it.
SUBST=()
show() {
    local line="$*"
    line="${line//$WORK/\$WORK}"
    line="${line//$BIN/aeroplant}"
    line="${line//$REPORT/gyro_psd_report}"
    line="${line//$PY/tools/python/.venv/bin/python}"
    line="${line//$ROOT\//}"
    local kv
    for kv in "${SUBST[@]}"; do
        line="${line//${kv%%=*}/${kv#*=}}"
    done
    echo "$line" >>"$WORK/commands.txt"
}

# Wait until FILE has a line containing TEXT (or PID died / TIMEOUT s passed).
wait_line() {
    local file=$1 text=$2 pid=$3 timeout=$4 t=0
    until grep -q "$text" "$file" 2>/dev/null; do
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "run.sh: process $pid ended before '$text'" >&2
            cat "$file" >&2
            exit 1
        fi
        sleep 0.2
        t=$((t + 1))
        if [ "$t" -gt $((timeout * 5)) ]; then
            echo "run.sh: no '$text' after $timeout s" >&2
            exit 1
        fi
    done
}

# The plant configuration: the daemon test fixture plus seeded moderate turbulence.
cp tests/fixtures/daemon/plant.toml "$WORK/plant.toml"
printf '\n[turbulence]\nmodel = "dryden"\nlevel = "moderate"\naltitude_m = 300\nseed = %s\n' "$TURB_SEED" >>"$WORK/plant.toml"
show "cp tests/fixtures/daemon/plant.toml $WORK/plant.toml"
show "printf '\\n[turbulence]\\nmodel = \"dryden\"\\nlevel = \"moderate\"\\naltitude_m = 300\\nseed = $TURB_SEED\\n' >> $WORK/plant.toml"

# E01 at the flight condition: the aeroelastic root of the named mode.
show "$BIN analyze config/cases/male-uav --scenario aeroelastic --elastic 6 --json > $WORK/analyze.json"
"$BIN" analyze config/cases/male-uav --scenario aeroelastic --elastic 6 --json >"$WORK/analyze.json"
# Every elastic root of an analyze JSON, one "NAME RE IM" line each (upper half plane).
roots() {
    "$PY" - "$1" <<'EOF'
import json, sys

def walk(v):
    if isinstance(v, dict):
        if str(v.get("mode", "")).startswith("elastic:") and "re" in v and "im" in v:
            yield v
        for x in v.values():
            yield from walk(x)
    elif isinstance(v, list):
        for x in v:
            yield from walk(x)

for r in walk(json.load(open(sys.argv[1]))):
    if r["im"] > 0:
        print(r["mode"].split(":", 1)[1], r["re"], r["im"])
EOF
}
read -r _ E01_RE E01_IM < <(roots "$WORK/analyze.json" | grep '^E01 ')
ROOTS="$(roots "$WORK/analyze.json" | awk '{printf "%s%s:%s:%s", (NR > 1 ? "," : ""), $1, $2, $3}')"
echo "E01: $E01_RE + ${E01_IM}i"

# The rigid model, and an aeroelastic model with E01 as its only elastic mode (isolates E01).
show "$BIN assemble config/cases/male-uav --scenario flight-dynamics -o $WORK/rigid.json"
"$BIN" assemble config/cases/male-uav --scenario flight-dynamics -o "$WORK/rigid.json"
show "$BIN assemble config/cases/male-uav --scenario aeroelastic --elastic 1 -o $WORK/e01.json"
"$BIN" assemble config/cases/male-uav --scenario aeroelastic --elastic 1 -o "$WORK/e01.json"
show "$BIN analyze config/cases/male-uav --scenario aeroelastic --elastic 1 --json > $WORK/analyze-e01.json"
"$BIN" analyze config/cases/male-uav --scenario aeroelastic --elastic 1 --json >"$WORK/analyze-e01.json"
read -r _ E01_ONLY_RE E01_ONLY_IM < <(roots "$WORK/analyze-e01.json" | grep '^E01 ')

declare -A READY TURB
for run in elastic rigid e01only; do
    id="gyro-psd-$run-$$"
    prefix="gpsd${run:0:1}$$_"
    port=$(free_port)
    zport=$(free_port)
    SUBST=("$id=\$ID_$run" "$prefix=\$PREFIX_$run" "127.0.0.1:$zport=127.0.0.1:\$ZPORT_$run" "--port $port=--port \$PORT_$run")
    model=()
    [ "$run" = rigid ] && model=(--model "$WORK/rigid.json")
    [ "$run" = e01only ] && model=(--model "$WORK/e01.json")
    show "$BIN run --config $WORK/plant.toml --mode lockstep ${model[*]:+${model[*]} }--plant-id $id --iox2-prefix $prefix --zenoh-listen tcp/127.0.0.1:$zport &"
    "$BIN" run --config "$WORK/plant.toml" --mode lockstep "${model[@]}" --plant-id "$id" \
        --iox2-prefix "$prefix" --zenoh-listen "tcp/127.0.0.1:$zport" \
        >"$WORK/daemon-$run.out" 2>"$WORK/daemon-$run.err" &
    dpid=$!
    PIDS+=("$dpid")
    wait_line "$WORK/daemon-$run.out" "aeroplant: ready" "$dpid" 900

    show "$BIN px4 --config $WORK/plant.toml --plant-id $id --transport iceoryx2 --iox2-prefix $prefix --port $port --seed $SENSOR_SEED --idle-timeout-s 20 &"
    "$BIN" px4 --config "$WORK/plant.toml" --plant-id "$id" --transport iceoryx2 --iox2-prefix "$prefix" \
        --port "$port" --seed "$SENSOR_SEED" --idle-timeout-s 20 \
        >"$WORK/px4-$run.out" 2>"$WORK/px4-$run.err" &
    bpid=$!
    PIDS+=("$bpid")
    wait_line "$WORK/px4-$run.out" "aeroplant px4: ready" "$bpid" 60
    READY[$run]="$(grep -m1 'aeroplant px4: ready' "$WORK/px4-$run.out" | sed "s/$prefix/\$PREFIX_$run/g; s/$id/\$ID_$run/g; s/127.0.0.1:$port/127.0.0.1:\$PORT_$run/g")"

    show "$PY tools/python/mock_px4.py --port $port --log $WORK/$run.csv --duration-s $DURATION_S --theta-ref $THETA0"
    "$PY" tools/python/mock_px4.py --port "$port" --log "$WORK/$run.csv" --duration-s "$DURATION_S" \
        --theta-ref "$THETA0" >"$WORK/mock-$run.out"
    tail -n1 "$WORK/mock-$run.out"

    wait "$bpid" || { echo "run.sh: bridge ($run) failed" >&2; cat "$WORK/px4-$run.err" >&2; exit 1; }
    tail -n1 "$WORK/px4-$run.out"
    show "kill -INT \$DAEMON"
    kill -INT "$dpid"
    wait "$dpid" || { echo "run.sh: daemon ($run) exit status $?" >&2; exit 1; }
    TURB[$run]="$(grep -ih 'turbulence' "$WORK/daemon-$run.out" "$WORK/daemon-$run.err" | head -n1 || true)"
done
trap - EXIT

SUBST=()
show "$REPORT --elastic $WORK/elastic.csv --rigid $WORK/rigid.csv --e01-only $WORK/e01only.csv --e01-re $E01_RE --e01-im $E01_IM --e01-only-root $E01_ONLY_RE,$E01_ONLY_IM --e01-in-vacuo-hz 2.519 --roots $ROOTS --commands $WORK/commands.txt --out tools/reports/gyro_psd --elastic-ready ... --rigid-ready ..."
"$REPORT" --elastic "$WORK/elastic.csv" --rigid "$WORK/rigid.csv" --e01-only "$WORK/e01only.csv" \
    --e01-re "$E01_RE" --e01-im "$E01_IM" --e01-only-root "$E01_ONLY_RE,$E01_ONLY_IM" --e01-in-vacuo-hz 2.519 \
    --roots "$ROOTS" --commands "$WORK/commands.txt" --out "$OUT" \
    --elastic-ready "${READY[elastic]}" --rigid-ready "${READY[rigid]}" --turbulence "${TURB[elastic]}"
echo "run.sh: logs in $WORK"
