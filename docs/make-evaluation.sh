#!/usr/bin/env bash
# Regenerates the strategy comparisons of EVALUATION.md: `podsearch compare` of every built-in
# strategy (in the paper's synchronous execution) and voronoi-rate in asynchronous execution,
# 16 seeds, 200 hidden targets per run, on each scenario below (CPU backend; the GPU computes
# the same numbers), and copies each summary.csv, summary.md (the table, as EVALUATION.md shows
# it), compare.png and, for static targets, bound.csv into docs/evaluation/<scenario>/; then the
# execution modes and partitions of voronoi-mc and voronoi-rate on three maps into
# docs/evaluation/<scenario>-modes/.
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
  scenarios=(paper-30x30 paper-30x30-random room-64 depot-ros drift-castaway drift-den312d)
fi
builtin="$("$bin" strategies | awk '{print $1}' | paste -sd, -)"
# one compare: scenario, strategies, output name under docs/evaluation/
compare() {
  local name="$1" strategies="$2" dest="$3"
  echo "== $dest"
  "$bin" compare "large-scenarios/$name.toml" --seeds 16 --targets 200 --quiet \
    --strategies "$strategies" --out "$tmp/$dest" | tee "$tmp/$dest.txt"
  mkdir -p "docs/evaluation/$dest"
  rm -f "docs/evaluation/$dest/bound.csv"
  cp "$tmp/$dest/summary.csv" "$tmp/$dest/summary.md" "$tmp/$dest/compare.png" "docs/evaluation/$dest/"
  # the optimal-search bound (static targets only)
  if [ -f "$tmp/$dest/bound.csv" ]; then cp "$tmp/$dest/bound.csv" "docs/evaluation/$dest/"; fi
}
for name in "${scenarios[@]}"; do
  compare "$name" "$builtin,voronoi-rate@async" "$name"
done
modes=voronoi-mc,voronoi-mc@async,voronoi-mc@geodesic,voronoi-rate,voronoi-rate@async,voronoi-rate@async+geodesic
for name in paper-30x30-random room-64 depot-ros; do
  if [ $# -eq 0 ] || [[ " $* " == *" $name "* ]]; then compare "$name" "$modes" "$name-modes"; fi
done

# Sensitivity (compare --sweep): the EDT of four strategies against beta, the sensing radius and
# the team size on two maps, 8 seeds each, into docs/evaluation/sensitivity/<map>/<key>/.
if [ $# -eq 0 ]; then
  for name in paper-30x30-random room-64; do
    for sweep in search.beta=0.05,0.2,0.5,0.8 search.sensing_radius=0.5,1,1.5,2.5 robots.random=2,4,8,16; do
      key="${sweep%%=*}"
      echo "== sensitivity: $name $key"
      "$bin" compare "large-scenarios/$name.toml" --seeds 8 --quiet \
        --strategies voronoi-mc,voronoi-rate@async,lawnmower,greedy,ergodic --sweep "$sweep" \
        --out "$tmp/sens-$name-$key" | tail -n 1
      dest="docs/evaluation/sensitivity/$name/$key"
      rm -rf "$dest"
      mkdir -p "$dest"
      cp "$tmp/sens-$name-$key/sweep.csv" "$tmp/sens-$name-$key/sweep.png" "$dest/"
    done
  done
fi

# Decentralized robots: voronoi-mc@decentralized against radio range and message loss on room-64,
# 6 seeds, into docs/evaluation/room-64-comm-range/ and docs/evaluation/room-64-loss/.
if [ $# -eq 0 ] || [[ " $* " == *" room-64 "* ]]; then
  for flag in "--comm-range 8,16,32,64,inf:comm-range" "--loss 0,0.1,0.3,0.5:loss"; do
    dest="docs/evaluation/room-64-${flag##*:}"
    echo "== decentralized: room-64 ${flag%%:*}"
    rm -rf "$dest"
    # shellcheck disable=SC2086
    "$bin" compare large-scenarios/room-64.toml --strategies voronoi-mc@decentralized \
      ${flag%%:*} --seeds 6 --quiet --out "$dest" | tail -n 1
  done
fi

# the tables of EVALUATION.md from the files just written (prose is written by hand)
if [ $# -eq 0 ]; then python3 docs/evaluation-page.py; fi
