#!/usr/bin/env bash
# Installs the Debian 12 packages wheelgait needs, if any is missing. Idempotent.
set -euo pipefail
packages=(build-essential cmake pkg-config libeigen3-dev libzmq3-dev cppzmq-dev libprotobuf-dev
  protobuf-compiler libgtest-dev libgmock-dev libbenchmark-dev libboost-dev python3-zmq
  python3-protobuf python3-numpy python3-matplotlib python3-pytest python3-setuptools python3-wheel
  python3-venv python3-pip libsodium-dev python3-distributed python3-tqdm python3-hypothesis)
# scripts/fuzz.sh also needs clang and its runtime (libFuzzer).
if [ "${WHEELGAIT_DEPS_FUZZ:-0}" = 1 ]; then packages+=(clang-14 libclang-rt-14-dev); fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "wheelgait: installing ${missing[*]}" >&2
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
