#!/usr/bin/env bash
# Regenerates the strategy comparisons of EVALUATION.md: `podsearch compare` of all six
# strategies, 16 seeds, 200 hidden targets per run, on each scenario below (CPU backend; the GPU
# computes the same numbers), and copies each summary.csv and compare.png into
# docs/evaluation/<scenario>/, with the table as Markdown (table.md) for EVALUATION.md.
#
#   docs/make-evaluation.sh [SCENARIO ...]     (default: all; a few minutes on 2 cores)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --bin podsearch --quiet
bin="${CARGO_TARGET_DIR:-$root/target}/release/podsearch"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
scenarios=("$@")
if [ ${#scenarios[@]} -eq 0 ]; then
  scenarios=(paper-30x30 room-64 depot-ros drift-castaway drift-den312d)
fi
for name in "${scenarios[@]}"; do
  echo "== $name"
  "$bin" compare "large-scenarios/$name.toml" --seeds 16 --targets 200 --quiet \
    --out "$tmp/$name" | tee "$tmp/$name.txt"
  mkdir -p "docs/evaluation/$name"
  cp "$tmp/$name/summary.csv" "$tmp/$name/compare.png" "docs/evaluation/$name/"
  python3 - "$tmp/$name/summary.csv" > "docs/evaluation/$name/table.md" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
def pct(r, k):
    f = lambda x: f"{100 * float(x):.1f}"
    return f"{f(r[k + '_median'])} [{f(r[k + '_p10'])}-{f(r[k + '_p90'])}]"
def num(x, d=1):
    return "inf" if x in ("inf", "") else f"{float(x):.{d}f}"
print("| strategy | detected at 25 % of T | 50 % of T | 100 % of T | T50 (runs) | T90 (runs) | distance / detected | target detection time (found) | min separation | close encounters |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for r in rows:
    n = r["n_seeds"]
    print(f"| `{r['strategy']}` | {pct(r, 'fraction_25')} | {pct(r, 'fraction_50')} | {pct(r, 'fraction_100')} "
          f"| {num(r['t50_median'])} ({r['t50_reached']}/{n}) | {num(r['t90_median'])} ({r['t90_reached']}/{n}) "
          f"| {num(r['distance_per_mass_median'], 0)} | {num(r['target_time_median'])} ({r['targets_detected']}/{r['targets_hidden']}) "
          f"| {num(r['min_separation_median'], 2)} | {r['close_encounters']} |")
PY
done
