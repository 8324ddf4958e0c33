#!/usr/bin/env bash
# Runs `kinecal experiment` and the NumPy/SciPy reference (experiment.py) on
# this machine, one after the other, and prints the CPU seconds (user + sys)
# of each and their ratio.
#
#   benches/reference/compare.sh             # cargo build --release first
#   NO_BUILD=1 benches/reference/compare.sh  # use the existing target/release/kinecal
#   PYTHON=python3.12 benches/reference/compare.sh
#
# Needs: cargo (unless NO_BUILD=1), python3 >= 3.11 with numpy and scipy.
# CPU time is measured with GNU time (/usr/bin/time -f %U+%S) when present,
# else with bash's `times` around a subshell. The reference runs single-threaded
# (OMP/OpenBLAS/MKL threads = 1); kinecal uses its own thread pool (rayon), so
# its CPU seconds are summed over its threads.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
python="${PYTHON:-python3}"
kinecal="$root/target/release/kinecal"

tmp="$(mktemp -d "${TMPDIR:-/tmp}/kinecal-compare.XXXXXX")"
trap 'rm -rf -- "$tmp"' EXIT INT TERM

export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

if [[ "${NO_BUILD:-0}" != 1 ]]; then
    echo "== cargo build --release" >&2
    (cd "$root" && cargo build --release --quiet)
fi
[[ -x "$kinecal" ]] || { echo "no $kinecal (build it, or unset NO_BUILD)" >&2; exit 1; }
"$python" -c 'import numpy, scipy, tomllib' 2>/dev/null || {
    echo "$python lacks numpy/scipy (pip install numpy scipy) or is older than 3.11" >&2
    exit 1
}

# cpu_seconds OUTFILE CMD...: runs CMD with stdout to OUTFILE, echoes user+sys seconds
cpu_seconds() {
    local out="$1"; shift
    if [[ -x /usr/bin/time ]] && /usr/bin/time -f %U true 2>/dev/null; then
        /usr/bin/time -f '%U+%S' -o "$tmp/time" "$@" >"$out"
        awk -F+ '{ printf "%.2f\n", $1 + $2 }' "$tmp/time"
    else
        # `times` prints the shell's, then its children's user and sys (XmY.YYYs)
        (
            "$@" >"$out"
            times
        ) | awk 'NR == 2 {
                s = 0
                for (i = 1; i <= 2; i++) { split($i, a, "m"); sub("s", "", a[2]); s += a[1] * 60 + a[2] }
                printf "%.2f\n", s }'
    fi
}

echo "== kinecal experiment --force --out <tmp>" >&2
k_cpu="$(cpu_seconds "$tmp/kinecal.txt" "$kinecal" experiment --force --out "$tmp/kinecal-experiment")"
echo "== python3 benches/reference/experiment.py" >&2
p_cpu="$(cpu_seconds "$tmp/reference.txt" "$python" "$here/experiment.py")"

echo
echo "kinecal (Table 6, verification poses):"
grep -E '^  (before|after), all' "$tmp/kinecal.txt" || true
echo
echo "reference (numpy/scipy):"
grep -E 'rank|verification,|cpu seconds' "$tmp/reference.txt" || true
echo
printf 'CPU seconds  kinecal   %8.2f\n' "$k_cpu"
printf 'CPU seconds  reference %8.2f\n' "$p_cpu"
awk -v k="$k_cpu" -v p="$p_cpu" 'BEGIN {
    if (k > 0) printf "ratio reference / kinecal: %.1f\n", p / k
    else print "ratio: kinecal took under 0.01 s of CPU" }'
