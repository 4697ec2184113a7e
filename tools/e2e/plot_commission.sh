#!/usr/bin/env bash
# The figures of docs/commissioning.md from a run of the commissioning e2e
# (tests/e2e/check_commission.sh BUILD writes BUILD/e2e-commission/):
#   OUT_DIR/commissioning-identify.png  the step test's record with the fitted model (pdr-identify --plot,
#                                      run with the offline command pdrd printed)
#   OUT_DIR/commissioning-runs.png      y and r of the proposed controller with the identified model and
#                                      with the true model, and their difference y − r from 40 s
#   tools/e2e/plot_commission.sh BUILD OUT_DIR
set -eu
build=$(cd "$1" && pwd)
out=$(mkdir -p "$2" && cd "$2" && pwd)
e2e=$build/e2e-commission
command -v gnuplot >/dev/null || { echo "plot_commission.sh: gnuplot is missing (apt-get install gnuplot-nox)" >&2; exit 2; }
record=$(ls "$e2e"/identify-*-step.csv | head -1)
# The offline command's options (after the record's path), as pdrd printed them (shell words);
# --tune, --margin, --set and --tuning, which only choose λ, dropped. One per line, for the array.
mapfile -t options < <(/usr/bin/python3 -c '
import json, shlex, sys
words = shlex.split(json.load(open(sys.argv[1]))["offline_command"])[2:]
skip = False
for w in words:
    if skip:
        skip = False
    elif w in ("--tune", "--margin", "--set", "--tuning"):
        skip = True
    else:
        print(w)' "$e2e/axis.identify.json")
# From the record's directory, so that the plot's title names the file, not this machine's path.
(cd "$e2e" && "$build/tools/offline_sim/pdr-identify" "$(basename "$record")" "${options[@]}" --plot "$out/commissioning-identify.png" >/dev/null)
model=$(sed -n 's/^model: *//p' "$e2e/axis.model.yaml" | sed 's/ *#.*//')
gnuplot <<GP
set terminal pngcairo size 1400,900 noenhanced font 'Sans,11' linewidth 1
set output '$out/commissioning-runs.png'
set datafile separator ','
set key outside right top
set grid
set multiplot layout 2,1 title 'proposed controller over vcan (emulator, 250 Hz): identified model $model vs the true model'
set ylabel 'rad/s'
plot '$e2e/axis.identified.trace.csv' every ::1 using 1:3 with lines lw 1 title 'y, identified model', \
     '$e2e/axis.true.trace.csv' every ::1 using 1:3 with lines lw 1 title 'y, true model', \
     '$e2e/axis.true.trace.csv' every ::1 using 1:2 with lines lw 1 dt 2 lc 'black' title 'r'
set xlabel 't (s)'
set ylabel 'y - r (rad/s)'
set xrange [40:*]
plot '$e2e/axis.identified.trace.csv' every ::1 using 1:(\$3-\$2) with lines lw 1 title 'identified model', \
     '$e2e/axis.true.trace.csv' every ::1 using 1:(\$3-\$2) with lines lw 1 title 'true model'
unset multiplot
GP
echo "$out/commissioning-identify.png $out/commissioning-runs.png"
