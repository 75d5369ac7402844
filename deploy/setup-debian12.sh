#!/usr/bin/env bash
# Installs every Debian 12 package that RoD's build, tests and demo need. Idempotent;
# only Debian's own packages, nothing else is downloaded.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config git
  libembree-dev libtbb-dev
  libopenimageio-dev openimageio-tools libopenexr-dev libpng-dev
  libopencv-dev
  libspdlog-dev libfmt-dev libexpected-dev
  libcli11-dev nlohmann-json3-dev libtinyobjloader-dev libxml2-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc libsqlite3-dev
  python3-grpcio python3-protobuf
  clang-14 libclang-rt-14-dev
  python3 python3-venv
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-debian12: all ${#packages[@]} packages already installed"
  exit 0
fi
echo "setup-debian12: installing ${#missing[@]} packages: ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
