#!/usr/bin/env bash
# Runs `kinecal experiment` and the NumPy/SciPy reference (experiment.py) on
# this machine, one after the other, and prints the CPU seconds (user + sys)
# of each and their ratio.
#
#   benches/reference/compare.sh             # cargo build --release first
#   NO_BUILD=1 benches/reference/compare.sh  # use the existing target/release/kinecal
#   PYTHON=python3.12 benches/reference/compare.sh
#   ROUNDS=3 BEFORE=/path/to/old/kinecal NO_BUILD=1 benches/reference/compare.sh
#
# ROUNDS: how many rounds (default 1); each round runs kinecal, then the
# reference. BEFORE: an earlier build of kinecal, timed in the same rounds
# (before, kinecal, reference, kinecal, before: each build on both sides of
# the reference, a build's figure for the round the mean of its two runs),
# so that a change is measured against it on one machine in one sitting.
# Every round's CPU seconds are printed, then their medians and the
# per-round ratios. A run that fails stops the script, naming it.
#
# Needs: cargo (unless NO_BUILD=1), python3 >= 3.11 with numpy and scipy.
# CPU time is measured with GNU time (/usr/bin/time -f %U+%S) when present,
# else with bash's `times` around a subshell. The reference runs single-threaded
# (OMP/OpenBLAS/MKL threads = 1); kinecal uses its own thread pool (rayon), so
# its CPU seconds are summed over its threads.
set -euo pipefail
# a command substitution that fails stops the script too (a failed run is not timed)
shopt -s inherit_errexit

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
python="${PYTHON:-python3}"
kinecal="$root/target/release/kinecal"
# the settings are checked first, before any build or run
rounds="${ROUNDS:-1}"
before="${BEFORE:-}"
[[ "$rounds" =~ ^[0-9]+$ ]] && ((10#$rounds >= 1)) || { echo "ROUNDS=$rounds: a whole number of rounds, 1 or more" >&2; exit 1; }
rounds=$((10#$rounds))
[[ -z "$before" || ( -f "$before" && -x "$before" ) ]] || { echo "BEFORE=$before: not an executable kinecal" >&2; exit 1; }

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

# failed OUTFILE CMD...: says which command failed, with the end of its output, and stops
failed() {
    local out="$1"; shift
    echo "failed: $*" >&2
    tail -n 5 "$out" >&2
    exit 1
}

# cpu_seconds OUTFILE CMD...: runs CMD with stdout to OUTFILE, echoes user+sys seconds
cpu_seconds() {
    local out="$1"; shift
    if [[ -x /usr/bin/time ]] && /usr/bin/time -f %U true 2>/dev/null; then
        /usr/bin/time -f '%U+%S' -o "$tmp/time" "$@" >"$out" || failed "$out" "$@"
        awk -F+ '{ printf "%.2f\n", $1 + $2 }' "$tmp/time"
    else
        # `times` prints the shell's, then its children's user and sys (XmY.YYYs)
        (
            "$@" >"$out" || failed "$out" "$@"
            times
        ) | awk 'NR == 2 {
                s = 0
                for (i = 1; i <= 2; i++) { split($i, a, "m"); sub("s", "", a[2]); s += a[1] * 60 + a[2] }
                printf "%.2f\n", s }'
    fi
}

# experiment_cpu BINARY TAG: the default experiment's CPU seconds with BINARY
experiment_cpu() {
    cpu_seconds "$tmp/$2.txt" "$1" experiment --force --out "$tmp/$2-experiment"
}

# mean A B: the round's figure of a build run twice
mean() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", (a + b) / 2 }'; }

k_all=() p_all=() b_all=()
for ((r = 1; r <= rounds; r++)); do
    if [[ -n "$before" ]]; then
        echo "== round $r: before, kinecal, reference, kinecal, before" >&2
        b1="$(experiment_cpu "$before" before)"
    else
        echo "== round $r: kinecal experiment --force --out <tmp>, then python3 benches/reference/experiment.py" >&2
    fi
    k1="$(experiment_cpu "$kinecal" kinecal)"
    p="$(cpu_seconds "$tmp/reference.txt" "$python" "$here/experiment.py")"
    if [[ -n "$before" ]]; then
        k2="$(experiment_cpu "$kinecal" kinecal)"
        b2="$(experiment_cpu "$before" before)"
        k_all+=("$(mean "$k1" "$k2")")
        b_all+=("$(mean "$b1" "$b2")")
        printf 'round %d: CPU seconds  before %s %s  kinecal %s %s  reference %s\n' "$r" "$b1" "$b2" "$k1" "$k2" "$p"
    else
        k_all+=("$k1")
        printf 'round %d: CPU seconds  kinecal %s  reference %s\n' "$r" "$k1" "$p"
    fi
    p_all+=("$p")
done

# median of the arguments
median() { printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
# ratio A B: A / B, or a note when B is below the clock's resolution
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b > 0) printf "%.1f", a / b; else printf "n/a (under 0.01 s)" }'; }

echo
echo "kinecal (Table 6, verification poses):"
grep -E '^  (before|after), all' "$tmp/kinecal.txt" || true
echo
echo "reference (numpy/scipy):"
grep -E 'rank|verification,|cpu seconds' "$tmp/reference.txt" || true
echo
k_cpu="$(median "${k_all[@]}")"
p_cpu="$(median "${p_all[@]}")"
what="CPU seconds"
if ((rounds > 1)); then
    what="CPU seconds, median of $rounds rounds"
fi
printf '%s  kinecal   %8.3f\n' "$what" "$k_cpu"
printf '%s  reference %8.3f\n' "$what" "$p_cpu"
r_ratios=() b_ratios=()
for ((r = 0; r < rounds; r++)); do
    r_ratios+=("$(ratio "${p_all[r]}" "${k_all[r]}")")
    if [[ -n "$before" ]]; then
        b_ratios+=("$(ratio "${b_all[r]}" "${k_all[r]}")")
    fi
done
echo "ratio reference / kinecal: ${r_ratios[*]}"
if [[ -n "$before" ]]; then
    printf '%s  before    %8.3f\n' "$what" "$(median "${b_all[@]}")"
    echo "ratio before / kinecal: ${b_ratios[*]}"
fi
