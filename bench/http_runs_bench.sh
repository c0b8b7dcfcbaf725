#!/usr/bin/env bash
# GET /v1/runs latency and throughput with N stored runs under concurrent load from wrk.
# usage: bench/http_runs_bench.sh [BUILD_DIR] [RUNS] [DURATION]   (defaults: build 10000 20s)
# Needs wrk (Debian: apt-get install wrk). Prints wrk's latency distribution for each scenario.
set -euo pipefail
BUILD=${1:-build}
RUNS=${2:-10000}
DURATION=${3:-20s}
REGOCAL="$BUILD/service/regocal"
TESTS="$BUILD/tests/test_service"
for b in "$REGOCAL" "$TESTS"; do [[ -x "$b" ]] || { echo "missing $b (build targets regocal and test_service)" >&2; exit 2; }; done
command -v wrk >/dev/null || { echo "wrk not found (apt-get install wrk)" >&2; exit 2; }

tmp=$(mktemp -d)
pid=""
cleanup() { [[ -n "$pid" ]] && kill -TERM "$pid" 2>/dev/null && wait "$pid" 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT

# Seed: real canonical forms and keys, one real result stored under every row (see the helper).
REGOCAL_SEED_DB="$tmp/runs.db" REGOCAL_SEED_RUNS="$RUNS" "$TESTS" "[.seed]" >/dev/null
"$REGOCAL" serve --db "$tmp/runs.db" --port 0 --workers 1 --http-threads 8 >"$tmp/url" 2>"$tmp/log" &
pid=$!
for _ in $(seq 1 100); do [[ -s "$tmp/url" ]] && break; sleep 0.1; done
url=$(head -n 1 "$tmp/url")
stored=$("$REGOCAL" runs list --db "$tmp/runs.db" --limit 10000 2>/dev/null | wc -l)
echo "server $url, $stored runs listed by the CLI (first 10000), $(nproc) cores"

# A cursor 50 pages deep, for the keyset scenario.
cursor=""
for _ in $(seq 1 50); do
  cursor=$(curl -sS "$url/v1/runs?limit=100${cursor:+&after=$cursor}" | jq -r .next)
done

scenario() {
  local name=$1 path=$2
  curl -sS -f -o /dev/null "$url$path" || { echo "warm-up failed for $path" >&2; exit 1; }
  echo "== $name: GET $path"
  echo "   wrk -t2 -c8 -d$DURATION --latency \"$url$path\""
  wrk -t2 -c8 -d"$DURATION" --latency "$url$path" | sed -n '/Latency Distribution/,/Requests\/sec/p'
}
scenario "newest page of 100 (summary)" "/v1/runs?limit=100"
scenario "newest page of 100 with inputs and results" "/v1/runs?limit=100&full=true"
scenario "experiment filter" "/v1/runs?experiment=box_settle&limit=100"
scenario "keyset page at depth 5000" "/v1/runs?limit=100&after=$cursor"
scenario "parameter range (json_extract)" "/v1/runs?limit=100&param=pairs.regolith-regolith.sliding_friction=0.3:0.4"
