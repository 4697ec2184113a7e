#!/usr/bin/env bash
# Offline checks of the configured systemd unit (no systemd as PID 1 needed), run by ctest:
#
#   check_unit.sh verify   LAYOUT_ENV [EXTRA_LINE]  systemd-analyze verify: exit 0 and not one message
#                                                   about the unit. ExecStart= is pointed at a stub
#                                                   executable (verify wants it to exist); EXTRA_LINE,
#                                                   if given, is added to [Service] (the self-test).
#   check_unit.sh security LAYOUT_ENV MAX           systemd-analyze security --offline=yes: the overall
#                                                   exposure must be <= MAX (e.g. 2.0); prints it and
#                                                   the exposed items.
#
# LAYOUT_ENV is build/systemd/install_layout.env, written by cmake/pdr_install.cmake.
# Failures print a line starting with "FAIL:".
set -euo pipefail

mode=${1:?mode: verify or security}
layout=${2:?path of install_layout.env}
# shellcheck source=/dev/null
source "$layout"
unit=${PDR_BUILD_UNIT:?install_layout.env names no unit}

fail() { echo "FAIL: $*"; exit 1; }

# PDR_SYSTEMD_ANALYZE: a stand-in, for the self-tests of the security check only.
analyze=${PDR_SYSTEMD_ANALYZE:-$(command -v systemd-analyze)} ||
  fail "systemd-analyze not found: install the Debian package systemd (tools/install-deps.sh)"
[[ -f $unit ]] || fail "no configured unit at $unit (re-run cmake)"

case "$mode" in
  verify)
    extra=${3:-}
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
    mkdir "$work/bin"
    printf '#!/bin/sh\nexit 0\n' > "$work/bin/pdrd"
    chmod 0755 "$work/bin/pdrd"
    # The file name gives the unit name, so the copy is pdrd.service too.
    sed -E "s#^ExecStart=[^ ]*/pdrd( |\$)#ExecStart=$work/bin/pdrd\1#" "$unit" > "$work/pdrd.service"
    grep -q "^ExecStart=$work/bin/pdrd " "$work/pdrd.service" || fail "no 'ExecStart=<dir>/pdrd ...' line in $unit"
    if [[ -n $extra ]]; then
      sed -i "/^\[Service\]/a $extra" "$work/pdrd.service"
    fi
    set +e
    out=$(cd "$work" && "$analyze" verify --man=no "$work/pdrd.service" 2>&1)
    rc=$?
    set -e
    [[ -n $out ]] && printf '%s\n' "$out"
    # Messages about other units (host units pulled in by After=/WantedBy=) are not ours to fix.
    ours=$(printf '%s\n' "$out" | grep -E "pdrd\.service|$work" || true)
    ((rc == 0)) || fail "systemd-analyze verify exited with $rc"
    [[ -z $ours ]] && { echo "systemd-analyze verify: $unit: no errors, no warnings"; exit 0; }
    fail "systemd-analyze verify warns about the unit"
    ;;
  security)
    max=${3:?maximum exposure, e.g. 2.0}
    [[ $max =~ ^[0-9]+(\.[0-9])?$ ]] || fail "maximum exposure '$max' is not of the form N or N.N"
    threshold=$(awk -v m="$max" 'BEGIN { printf "%d", m * 10 + 0.5 }')
    set +e
    out=$("$analyze" security --offline=yes --threshold="$threshold" --no-pager "$unit" 2>&1)
    rc=$?
    set -e
    # Show what is still exposed, then the verdict.
    printf '%s\n' "$out" | grep -E '^✗' || true
    figure=$(printf '%s\n' "$out" | sed -nE 's/.*Overall exposure level for pdrd\.service: ([0-9]+\.[0-9]+).*/\1/p')
    [[ -n $figure ]] || { printf '%s\n' "$out"; fail "no 'Overall exposure level' in the output (exit $rc)"; }
    echo "systemd-analyze security: exposure $figure (allowed <= $max)"
    if awk -v e="$figure" -v m="$max" 'BEGIN { exit !(e > m + 1e-9) }'; then
      fail "exposure $figure is above $max"
    fi
    # --threshold is the same check done by systemd itself: both must agree.
    ((rc == 0)) || fail "systemd-analyze security --threshold=$threshold exited with $rc although the figure is $figure"
    echo "PASS: exposure $figure <= $max"
    ;;
  *)
    fail "unknown mode '$mode'"
    ;;
esac
