#!/usr/bin/env bash
# Build the slipper firmware with Debian's Arduino toolchain (no downloads):
#   apt-get install gcc-avr avr-libc arduino-core-avr arduino-builder
# Usage: firmware/build.sh [BUILD_DIR] [BOARD]   (BOARD: nano (default), nano-old, uno)
#   SLIPPER_BAUD=115200 firmware/build.sh ...   another serial speed (a Bluetooth module's:
#   docs/hardware.md), passed to the sketch as -DSLIPPER_BAUD
# Prints the flash and RAM use; the ELF and HEX land in BUILD_DIR (default: firmware/build).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here/build}"
board="${2:-nano}"
case "$board" in
  nano) fqbn="arduino:avr:nano:cpu=atmega328" ;;
  nano-old) fqbn="arduino:avr:nano:cpu=atmega328old" ;;
  uno) fqbn="arduino:avr:uno" ;;
  *) echo "unknown board $board (nano, nano-old, uno)" >&2; exit 2 ;;
esac
for tool in arduino-builder avr-gcc avr-size; do
  command -v "$tool" >/dev/null || {
    echo "missing $tool: apt-get install gcc-avr avr-libc arduino-core-avr arduino-builder" >&2
    exit 3
  }
done
mkdir -p "$out"
# gcc-avr 5.4's C++ <float.h> lacks DECIMAL_DIG, which the Arduino core's headers use.
flags="-DDECIMAL_DIG=__DECIMAL_DIG__"
if [ -n "${SLIPPER_BAUD:-}" ]; then
  case "$SLIPPER_BAUD" in
    *[!0-9]*) echo "SLIPPER_BAUD=$SLIPPER_BAUD: expected a whole number of baud" >&2; exit 2 ;;
  esac
  flags="$flags -DSLIPPER_BAUD=${SLIPPER_BAUD}UL"
fi
arduino-builder -compile -quiet \
  -hardware /usr/share/arduino/hardware -hardware /usr/share/arduino-builder \
  -tools /usr/bin -fqbn "$fqbn" \
  -prefs "compiler.cpp.extra_flags=$flags" \
  -build-path "$out" "$here/slipper/slipper.ino" >"$out/build.log" 2>&1 || {
  cat "$out/build.log" >&2
  exit 1
}
grep -E "^(Sketch uses|Global variables use)" "$out/build.log" || true
avr-size -C --mcu=atmega328p "$out/slipper.ino.elf" | grep -E "Program|Data" || true
echo "ELF: $out/slipper.ino.elf"
