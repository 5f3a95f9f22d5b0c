# The foundation's transport conformance module on the SocketCAN backend over vcan0, plus the
# missing-interface error on a CAN-capable kernel.
set -euo pipefail
RAILRIG_VCAN=vcan0 "$TRANSPORT_TEST_BIN" --include-ignored --test-threads=1 --show-output
