#!/usr/bin/env bash
# The deployment test: the README's deployment steps and deploy/*.service under a real systemd
# (PID 1), in a QEMU VM (TCG) booting Debian's kernel with the CAN modules from a Debian root
# filesystem made by debootstrap (cached in .cache/deploy). A vcan interface named can0 stands in
# for the train's (deploy/bench). The README's blocks after the "deploy-test" markers are what
# runs: the `cargo build` line on this host, every other line inside the VM, as written.
#
# The VM boots twice: first boot installs and enables (README), then reboots; the second boot
# checks what must hold on a train that was just switched on (tests/deploy/guest.sh), powers
# off, and this script checks the captures with the tools nobody here wrote (cantools, mcap).
# Usage: tests/deploy/run.sh        (DEPLOY_KEEP=1 keeps the results folder)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
CACHE=$ROOT/.cache/deploy
mkdir -p "$CACHE"
. "$ROOT/scripts/apt.sh"
. "$ROOT/tests/vcan/kernel.sh"
log() { echo "[deploy] $*"; }

need() { # need CMD PACKAGE...
  command -v "$1" >/dev/null 2>&1 && return 0
  log "installing ${*:2}"
  if [ -z "${APT_UPDATED:-}" ]; then apt_get update -qq; APT_UPDATED=1; fi
  apt_get install -y -qq "${@:2}" >/dev/null
}
need qemu-system-x86_64 qemu-system-x86
need debootstrap debootstrap
need mke2fs e2fsprogs
fetch_kernel

# --- the root filesystem (cached by its recipe) ------------------------------------------------
PACKAGES=systemd,systemd-sysv,udev,dbus,iproute2,can-utils,kmod,initramfs-tools,procps,sudo,util-linux
# Bump IMAGE_VERSION when the image recipe below changes.
IMAGE_VERSION=2
RECIPE=$(echo "$IMAGE_VERSION $PACKAGES $KVER" | sha256sum | cut -c1-12)
IMAGE=$CACHE/rootfs-$RECIPE.ext4
INITRD=$CACHE/initrd-$RECIPE.img
if [ ! -f "$IMAGE" ] || [ ! -f "$INITRD" ]; then
  rm -f "$CACHE"/rootfs-*.ext4 "$CACHE"/initrd-*.img
  # The debootstrapped tree is kept (by its package list) so a change below rebuilds in seconds.
  R=$CACHE/rootfs-base
  BASE="$PACKAGES"
  if [ "$(cat "$R/.debootstrap-done" 2>/dev/null)" != "$BASE" ]; then
    rm -rf "$R"
    log "debootstrap bookworm (once; cached as $(basename "$IMAGE"))"
    debootstrap --variant=minbase --include="$PACKAGES" bookworm "$R" http://deb.debian.org/debian > "$CACHE/debootstrap.log" 2>&1 ||
      { tail -n 20 "$CACHE/debootstrap.log"; exit 1; }
    echo "$BASE" > "$R/.debootstrap-done"
  fi
  rm -rf "$R/lib/modules/$KVER"
  mkdir -p "$R/lib/modules"
  cp -a "$KROOT/lib/modules/$KVER" "$R/lib/modules/"
  cp "$KROOT/boot/config-$KVER" "$R/boot/"
  chroot "$R" depmod "$KVER"
  # The initramfs only has to mount the root disk: virtio and ext4 are modules in Debian's kernel.
  printf '%s\n' virtio_pci virtio_blk ext4 > "$R/etc/initramfs-tools/modules"
  sed -i 's/^MODULES=.*/MODULES=list/' "$R/etc/initramfs-tools/initramfs.conf"
  chroot "$R" mkinitramfs -o /boot/initrd.img "$KVER"
  cp "$R/boot/initrd.img" "$INITRD.tmp"
  echo railrig-deploy-test > "$R/etc/hostname"
  printf '127.0.0.1 localhost\n127.0.1.1 railrig-deploy-test\n' > "$R/etc/hosts"
  cat > "$R/etc/fstab" <<'FSTAB'
/dev/vda / ext4 rw,errors=remount-ro 0 1
repo /mnt/repo 9p trans=virtio,version=9p2000.L,ro,msize=262144,nofail 0 0
results /mnt/results 9p trans=virtio,version=9p2000.L,rw,msize=262144,nofail 0 0
FSTAB
  mkdir -p "$R/mnt/repo" "$R/mnt/results"
  printf '%s\n' 9pnet_virtio 9p > "$R/etc/modules-load.d/9p.conf"
  # The test driver: after the system is up, the stage script from the shared repository.
  cat > "$R/etc/systemd/system/deploy-test.service" <<'UNIT'
[Unit]
Description=railrig deployment test driver
After=multi-user.target mnt-repo.mount mnt-results.mount
Requires=mnt-repo.mount mnt-results.mount
[Service]
Type=oneshot
TimeoutStartSec=infinity
ExecStart=/bin/bash /mnt/repo/tests/deploy/guest.sh
[Install]
WantedBy=multi-user.target
UNIT
  chroot "$R" systemctl enable deploy-test.service >/dev/null 2>&1
  # The host's copy of the repository is read as root (9p passthrough): a plain root login.
  chroot "$R" passwd -d root >/dev/null
  rm -rf "$R/var/cache/apt/archives"/*.deb
  mke2fs -q -t ext4 -d "$R" -L root "$IMAGE.tmp" 2G
  mv "$INITRD.tmp" "$INITRD" && mv "$IMAGE.tmp" "$IMAGE"
fi

# --- the README's blocks -------------------------------------------------------------------
RESULTS=$(mktemp -d /tmp/railrig-deploy.XXXXXX)
if [ -n "${DEPLOY_KEEP:-}" ]; then trap 'echo "[deploy] results kept in $RESULTS"' EXIT; else trap 'rm -rf "$RESULTS"' EXIT; fi
block() { # block MARKER: the fenced block after <!-- deploy-test: MARKER --> in the README
  awk -v m="<!-- deploy-test: $1 -->" '$0 == m {f = 1; next} f && /^```/ {if (in_) exit; in_ = 1; next} f && in_' "$ROOT/README.md"
}
block can-bench > "$RESULTS/can.sh"
block install > "$RESULTS/install-all.sh"
[ -s "$RESULTS/can.sh" ] && [ -s "$RESULTS/install-all.sh" ] || { log "README: a deploy-test block is missing"; exit 1; }
grep '^cargo ' "$RESULTS/install-all.sh" > "$RESULTS/build.sh"
grep -v '^cargo ' "$RESULTS/install-all.sh" > "$RESULTS/install.sh"
log "host: $(cat "$RESULTS/build.sh")"
t0=$SECONDS
(cd "$ROOT" && bash -euo pipefail "$RESULTS/build.sh")
log "train binary built in $((SECONDS - t0)) s: $(stat -c %s "$ROOT/target/release/rig") bytes"
# What goes on the train has no study in it: neither in its dependency tree nor its commands.
TRAIN_FEATURES=$(sed -n 's/^cargo build .*-p rig //p' "$RESULTS/build.sh")
TREE=$(cd "$ROOT" && cargo tree -q -p rig $TRAIN_FEATURES -e normal --prefix none | sort -u)
if grep -E '^(plant-emulator|rustfft|indicatif) ' <<< "$TREE"; then log "the train build links the study"; exit 1; fi
if "$ROOT/target/release/rig" --help | grep -E '^  (sim|report|inject|tour) '; then log "the train binary has study or bench commands"; exit 1; fi
log "train binary ($TRAIN_FEATURES): $(wc -l <<< "$TREE") crates, none of plant-emulator, rustfft, indicatif; commands: $("$ROOT/target/release/rig" --help | sed -n 's/^  \([a-z]*\) .*/\1/p' | tr '\n' ' ')"
# The emulator plays the vehicle inside the VM (a test tool, not deployed): the debug build that
# `cargo test --workspace` made (a no-op after the test run; see tests/vcan/run.sh).
(cd "$ROOT" && cargo test --quiet --workspace --no-run)
echo "/mnt/repo/target/debug/plant-emulator" > "$RESULTS/emulator-path"

log "booting $KVER with systemd as PID 1 under QEMU (TCG)"
t0=$SECONDS
timeout 1500 qemu-system-x86_64 -accel tcg -m 2G -smp 2 -nographic -no-user-config -nic none \
  -kernel "$VMLINUZ" -initrd "$INITRD" \
  -append "root=/dev/vda rw console=ttyS0 panic=-1 systemd.show_status=1" \
  -drive "file=$IMAGE,if=virtio,format=raw,snapshot=on" \
  -virtfs "local,path=$ROOT,mount_tag=repo,security_model=none,readonly=on" \
  -virtfs "local,path=$RESULTS,mount_tag=results,security_model=none" \
  > "$RESULTS/console.log" 2>&1 < /dev/null || true
log "VM ran $((SECONDS - t0)) s"

rc=$(cat "$RESULTS/deploy.rc" 2>/dev/null || echo "none")
sed -n 's/^FIGURE /  /p' "$RESULTS/guest.log" 2>/dev/null || true
if [ "$rc" != 0 ]; then
  echo "FAIL deploy (guest exit $rc); its output:"
  sed 's/^/    | /' "$RESULTS/guest.log" 2>/dev/null | tail -n 80 || true
  echo "    console:"; tail -n 40 "$RESULTS/console.log" | sed 's/^/    | /'
  exit 1
fi
"$ROOT/.venv-test/bin/python" "$ROOT/tests/deploy/check_captures.py" "$ROOT" "$RESULTS"
echo "PASS deploy"
