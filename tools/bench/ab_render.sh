#!/usr/bin/env bash
# A/B timing of two manylights binaries on one render, alternated round by round (ABBA:
# which goes first swaps every round, as going first or second has shown a bias of a few
# percent here) so that the machine's drift lands on both alike; prints each round and
# the medians.
#   tools/bench/ab_render.sh OLD_BIN NEW_BIN ROUNDS -- render ARGS...
# The time is the render's own (the EXR's `seconds` metadata via the summary line), not
# the process's, so loading is left out.
set -euo pipefail
old=$1 new=$2 rounds=$3; shift 3
[ "$1" = "--" ] && shift
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
secs() { "$1" "${@:2}" -o "$tmp/ab.exr" 2>&1 | sed -n 's/.* in \([0-9.]*\) s (load.*/\1/p'; }
a=(); b=()
for ((r = 0; r < rounds; r++)); do
  if ((r % 2 == 0)); then
    ta=$(secs "$old" "$@"); tb=$(secs "$new" "$@")
  else
    tb=$(secs "$new" "$@"); ta=$(secs "$old" "$@")
  fi
  a+=("$ta"); b+=("$tb")
  echo "round $r: old $ta s, new $tb s"
done
python3 - "${a[*]}" "${b[*]}" <<'PY'
import statistics as s, sys
a = [float(x) for x in sys.argv[1].split()]; b = [float(x) for x in sys.argv[2].split()]
r = [x / y for x, y in zip(a, b)]
print(f"median old {s.median(a):.3f} s, new {s.median(b):.3f} s; old/new median of rounds {s.median(r):.3f} (min {min(r):.3f}, max {max(r):.3f})")
PY
