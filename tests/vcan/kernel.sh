# Sourced by the VM suites (tests/vcan, tests/deploy): Debian's kernel with the CAN modules, the
# package that linux-image-amd64 depends on today, unpacked into the vcan cache (not installed).
# Sets KVER, KROOT (the unpacked package) and VMLINUZ. Needs apt_get (scripts/apt.sh).
fetch_kernel() {
  local cache=${VM_CACHE:-$ROOT/.cache/vcan}
  mkdir -p "$cache"
  if [ -z "${KPKG:-}" ]; then
    [ -n "${APT_UPDATED:-}" ] || { apt_get update -qq; APT_UPDATED=1; }
    KPKG=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
  fi
  [ -n "$KPKG" ] || { echo "cannot find the kernel package behind linux-image-amd64" >&2; return 1; }
  KVER=${KPKG#linux-image-}
  KROOT=$cache/$KVER
  if [ ! -f "$KROOT/boot/vmlinuz-$KVER" ]; then
    echo "[vm] fetching $KPKG"
    rm -rf "$KROOT" && mkdir -p "$KROOT"
    (cd "$cache" && rm -f "${KPKG}"_*.deb && apt_get download -qq "$KPKG" 2>/dev/null)
    dpkg -x "$cache/${KPKG}"_*.deb "$KROOT"
  fi
  VMLINUZ=$KROOT/boot/vmlinuz-$KVER
}
