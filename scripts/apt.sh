# Sourced by the test scripts: apt-get that waits for the dpkg lock instead of failing at once
# (a fresh machine may still be running its own apt when CI starts), and retries a failed call
# twice (mirror hiccups).
apt_get() {
  local try
  for try in 1 2 3; do
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=300 "$@" && return 0
    [ "$try" = 3 ] || { echo "apt-get $1 failed; retrying in 20 s" >&2; sleep 20; }
  done
  return 1
}
