#!/usr/bin/env bash
# Installs, with apt-get, only the Debian packages of the project that are
# missing. Idempotent; quick (one dpkg-query) when everything is there.
set -euo pipefail
pkgs=(g++ make libeigen3-dev libcomedi-dev libyaml-dev libsocketcan-dev
      libgtest-dev libbenchmark-dev can-utils python3-yaml python3-matplotlib
      python3-can valgrind rt-tests liborocos-kdl-dev)
# Extra groups: "image" for the boot image and the emulated target test,
# "fuzz" for the libFuzzer targets and sanitizer builds.
for g in "$@"; do
  case "$g" in
    image) pkgs+=(qemu-system-x86 busybox-static kmod cpio xz-utils zstd iproute2) ;;
    fuzz)  pkgs+=(clang-14 libclang-rt-14-dev) ;;
    *) echo "install-deps: unknown group '$g'" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${pkgs[@]}"; do
  st=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$st" == "install ok installed" ]] || missing+=("$p")
done
[[ ${#missing[@]} -eq 0 ]] && exit 0
if [[ $(id -u) -ne 0 ]]; then
  echo "install-deps: missing packages: ${missing[*]} (run as root or install them)" >&2
  exit 1
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
