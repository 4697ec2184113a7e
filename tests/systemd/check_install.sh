#!/usr/bin/env bash
# Install-layout checks, run by ctest (label unit); nothing is installed outside a temporary DESTDIR.
#
#   check_install.sh layout   CMAKE BUILD_DIR LAYOUT_ENV SOURCE_DIR
#       `cmake --install BUILD_DIR --prefix P` into a fresh DESTDIR, for P = /usr (Debian) and
#       P = /opt/pdr, and checks the tree: the programs, the unit (whose ExecStart= must name the
#       installed binary and config for P), sysusers.d/pdr.conf, <sysconfdir>/pdr/pdrd.yaml if
#       config/pdrd.yaml exists (and that an existing one is kept), the docs, and that every file of
#       the install manifest landed under DESTDIR.
#   check_install.sh sysusers SOURCE_DIR
#       systemd-sysusers on systemd/pdr.sysusers into a temporary root (as root; otherwise
#       --dry-run): it must create the system user and group pdr with no login shell.
#
# Failures print a line starting with "FAIL:".
set -euo pipefail

fail() { echo "FAIL: $*"; exit 1; }
work=$(mktemp -d)
cleanup() { rm -rf "$work"; }
trap cleanup EXIT

check_layout() {
  local cmake=$1 build=$2 layout=$3 src=$4
  # shellcheck source=/dev/null
  source "$layout"
  # `cmake --install` rewrites the build tree's install_manifest.txt: keep the user's.
  local manifest=$build/install_manifest.txt
  if [[ -f $manifest ]]; then
    cp -p "$manifest" "$work/install_manifest.saved"
    trap 'mv -f "$work/install_manifest.saved" "'"$manifest"'"; cleanup' EXIT
  else
    trap 'rm -f "'"$manifest"'"; cleanup' EXIT
  fi

  # install_one PREFIX SYSCONFDIR: SYSCONFDIR is what GNUInstallDirs must give for PREFIX.
  install_one() {
    local prefix=$1 etc=$2 dest=$work/root$3
    mkdir -p "$dest"
    under() { if [[ $1 == /* ]]; then echo "$1"; else echo "$prefix/$1"; fi; }
    echo "== cmake --install --prefix $prefix, DESTDIR=$dest"
    DESTDIR=$dest "$cmake" --install "$build" --prefix "$prefix" > "$work/install.log" 2>&1 ||
      { cat "$work/install.log"; fail "cmake --install --prefix $prefix failed"; }

    local bindir; bindir=$(under "$CMAKE_INSTALL_BINDIR")
    [[ -n $PDR_PROGRAMS ]] || fail "no program has an install rule (pdr-sim at least should)"
    for p in $PDR_PROGRAMS; do
      [[ -x $dest$bindir/$p && -f $dest$bindir/$p ]] || fail "$bindir/$p not installed (or not executable)"
      echo "ok  $bindir/$p"
    done

    local unit; unit=$(under "$PDR_SYSTEMD_UNIT_DIR")/pdrd.service
    [[ -f $dest$unit ]] || fail "$unit not installed (PDR_SYSTEMD_UNIT_DIR=$PDR_SYSTEMD_UNIT_DIR)"
    local exec="ExecStart=$bindir/pdrd --config $etc/pdr/pdrd.yaml"
    grep -qxF "$exec" "$dest$unit" ||
      fail "$unit: expected '$exec', found '$(grep '^ExecStart=' "$dest$unit")'"
    grep -q '@[A-Z_]*@' "$dest$unit" && fail "$unit: unsubstituted @VARIABLE@ left"
    echo "ok  $unit ($exec)"

    local sysusers; sysusers=$(under "$PDR_SYSUSERS_DIR")/pdr.conf
    cmp -s "$dest$sysusers" "$src/systemd/pdr.sysusers" || fail "$sysusers missing or not systemd/pdr.sysusers"
    echo "ok  $sysusers"

    local config=$etc/pdr/pdrd.yaml
    if [[ -f $PDR_DEFAULT_CONFIG ]]; then
      cmp -s "$dest$config" "$PDR_DEFAULT_CONFIG" || fail "$config missing or not config/pdrd.yaml"
      echo "ok  $config"
      # A site's edited config survives a re-install.
      echo "# edited by the site" >> "$dest$config"
      DESTDIR=$dest "$cmake" --install "$build" --prefix "$prefix" > "$work/install.log" 2>&1 ||
        { cat "$work/install.log"; fail "second cmake --install --prefix $prefix failed"; }
      grep -qx "# edited by the site" "$dest$config" || fail "re-install overwrote the site's $config"
      echo "ok  $config kept on re-install"
    else
      [[ ! -e $dest$config ]] || fail "$config installed although config/pdrd.yaml does not exist"
      echo "--  $config: config/pdrd.yaml does not exist (yet), nothing to install"
    fi

    local docdir=$prefix/share/doc/pdr
    [[ -f $dest$docdir/README.md ]] || fail "$docdir/README.md not installed"
    [[ -n $(find "$dest$docdir/examples/scenarios" -name '*.yaml' 2>/dev/null) ]] ||
      fail "no scenarios in $docdir/examples/scenarios"
    echo "ok  $docdir"

    # The manifest lists the paths without DESTDIR; each must have landed under DESTDIR.
    [[ -f $manifest ]] || fail "cmake --install wrote no $manifest"
    local f n=0
    while IFS= read -r f; do
      [[ -z $f ]] && continue
      [[ -f $dest$f ]] || fail "$f (install manifest) is not under DESTDIR"
      n=$((n + 1))
    done < "$manifest"
    echo "ok  all $n files of the install manifest are under DESTDIR"
  }

  install_one /usr /etc /usr-prefix
  install_one /opt/pdr /etc/opt/pdr /opt-prefix
  echo "PASS: install layout"
}

check_sysusers() {
  local src=$1
  local sysusers; sysusers=$(command -v systemd-sysusers) ||
    fail "systemd-sysusers not found: install the Debian package systemd (tools/install-deps.sh)"
  local conf=$src/systemd/pdr.sysusers
  if ((EUID == 0)); then
    mkdir -p "$work/root/etc"
    "$sysusers" --root="$work/root" "$conf"
    local passwd; passwd=$(grep '^pdr:' "$work/root/etc/passwd") || fail "no user pdr in the new passwd"
    echo "passwd: $passwd"
    [[ $passwd =~ ^pdr:x:([0-9]+):([0-9]+):pdr\ control\ daemon:/:(/usr/sbin/nologin|/sbin/nologin)$ ]] ||
      fail "unexpected passwd entry '$passwd'"
    local uid=${BASH_REMATCH[1]} gid=${BASH_REMATCH[2]}
    ((uid < 1000)) || fail "uid $uid is not a system uid"
    grep -qx "pdr:x:$gid:" "$work/root/etc/group" || fail "no group pdr with gid $gid"
  else
    local out; out=$("$sysusers" --dry-run --root="$work/root" "$conf" 2>&1)
    printf '%s\n' "$out"
    grep -q "Creating user 'pdr' (pdr control daemon)" <<<"$out" || fail "systemd-sysusers would not create pdr"
  fi
  echo "PASS: sysusers"
}

case "${1:-}" in
  layout) shift; check_layout "$@" ;;
  sysusers) shift; check_sysusers "$@" ;;
  *) fail "usage: check_install.sh layout CMAKE BUILD_DIR LAYOUT_ENV SOURCE_DIR | sysusers SOURCE_DIR" ;;
esac
