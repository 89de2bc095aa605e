#!/bin/sh
# Installs the Debian packages hsusim needs to build and test, skipping what is present.
# Usage: deploy/install-deps.sh [build|test|all]   (default: all)
# Each package and why it is here is listed in README.md ("Dependencies").
set -eu
what=${1:-all}
build_pkgs="build-essential cmake pkg-config libsundials-dev libjansson-dev libsqlite3-dev
  libmicrohttpd-dev liblapacke-dev liblapack-dev zlib1g-dev libcminpack-dev sqlite3 curl
  libcurl4-openssl-dev libpq-dev
  libjs-chart.js"
test_pkgs="valgrind postgresql-15 python3-jsonschema python3-yaml python3-owslib clang libclang-rt-14-dev wrk
  podman runc buildah debootstrap catatonit containernetworking-plugins iptables chromium nodejs
  podman-compose golang-github-containernetworking-plugin-dnsname"
case "$what" in
  build) pkgs=$build_pkgs ;;
  test|all) pkgs="$build_pkgs $test_pkgs" ;;
  *) echo "usage: $0 [build|test|all]" >&2; exit 2 ;;
esac
missing=""
for p in $pkgs; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
# Stock bookworm's nodejs package ships no npm (the browser and OpenAPI tests install their
# pinned npm tools with it): add Debian's npm when the test tools are wanted and npm is absent.
if [ "$what" != build ] && ! command -v npm >/dev/null 2>&1; then
  dpkg-query -W -f='${Status}' npm 2>/dev/null | grep -q "install ok installed" || missing="$missing npm"
fi
[ -z "$missing" ] && exit 0
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing packages:$missing (run as root, or install them)" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends $missing
