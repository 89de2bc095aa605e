#!/usr/bin/env bash
# podman-env.sh: a self-contained podman setup for building and running the hsusim image on
# a machine with no container registry (docs: docs/parts/deploy-web.md).
#
# It keeps everything in one persistent cache folder, so that repeated runs reuse the base
# image and podman's layer cache:
#   $HSUSIM_PODMAN_DIR            (default /var/tmp/hsusim-podman)
#     conf/containers.conf        runc (crun fails on hybrid cgroup v1), explicit ulimits
#     conf/storage.conf           overlay driver, graphroot and runroot below this folder
#     storage/ run/ tmp/          podman's image store, run state, temporary files
# and it makes localhost/bookworm-base with `debootstrap --variant=minbase bookworm` from the
# mirror in /etc/apt/sources.list.d/debian.sources, only when that image is missing.
#
# Use:
#   source deploy/podman-env.sh            exports CONTAINERS_CONF, CONTAINERS_STORAGE_CONF,
#                                          TMPDIR and ensures the base image
#   deploy/podman-env.sh podman images     runs one command in that environment
#   deploy/podman-env.sh --base-only       only (re)creates what is missing, prints the paths
# HSUSIM_PODMAN_REBUILD_BASE=1 forces a new base image.

hsusim_podman_setup() {
  local dir=${HSUSIM_PODMAN_DIR:-/var/tmp/hsusim-podman}
  mkdir -p "$dir/conf" "$dir/storage" "$dir/run" "$dir/tmp" || return 1
  # The config files are written once per content: rewriting an identical file is harmless,
  # and changing graphroot under an existing store is what podman calls a mismatch.
  cat >"$dir/conf/containers.conf.new" <<EOF
[containers]
default_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]
[engine]
runtime = "runc"
tmp_dir = "$dir/tmp/libpod"
EOF
  cat >"$dir/conf/storage.conf.new" <<EOF
[storage]
driver = "overlay"
graphroot = "$dir/storage"
runroot = "$dir/run"
EOF
  local f
  for f in containers.conf storage.conf; do
    if cmp -s "$dir/conf/$f.new" "$dir/conf/$f"; then
      rm -f "$dir/conf/$f.new"
    else
      mv "$dir/conf/$f.new" "$dir/conf/$f"
    fi
  done
  export CONTAINERS_CONF="$dir/conf/containers.conf"
  export CONTAINERS_STORAGE_CONF="$dir/conf/storage.conf"
  export TMPDIR="$dir/tmp"
  export HSUSIM_PODMAN_DIR="$dir"
}

# The first http URI of the bookworm suite in the host's deb822 sources file.
hsusim_debian_mirror() {
  local src=/etc/apt/sources.list.d/debian.sources
  if [ -r "$src" ]; then
    awk '/^URIs:/ {print $2; exit}' "$src"
  else
    echo "http://deb.debian.org/debian"
  fi
}

# The base image, made at most once at a time: every user of this file (build-image.sh, the
# container tests, which ctest runs side by side) sources it, and on a machine without the
# base two of them would debootstrap at once. The second waits for the lock, then finds the
# image. (build-image.sh takes a lock of its own for the hsusim image.)
hsusim_podman_base() {
  (
    flock 8
    hsusim_podman_base_make
  ) 8>"$HSUSIM_PODMAN_DIR/tmp/base.lock"
}

hsusim_podman_base_make() {
  if [ "${HSUSIM_PODMAN_REBUILD_BASE:-0}" != 1 ] && podman image exists localhost/bookworm-base; then
    return 0
  fi
  command -v debootstrap >/dev/null || { echo "podman-env: debootstrap is missing" >&2; return 1; }
  local mirror rootfs t0
  mirror=$(hsusim_debian_mirror)
  rootfs="$HSUSIM_PODMAN_DIR/tmp/rootfs.$$"
  t0=$(date +%s)
  rm -rf "$rootfs"
  echo "podman-env: debootstrap bookworm from $mirror (once; cached as localhost/bookworm-base)" >&2
  if ! debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$HSUSIM_PODMAN_DIR/tmp/debootstrap.log" 2>&1; then
    echo "podman-env: debootstrap failed, log: $HSUSIM_PODMAN_DIR/tmp/debootstrap.log" >&2
    tail -20 "$HSUSIM_PODMAN_DIR/tmp/debootstrap.log" >&2
    rm -rf "$rootfs"
    return 1
  fi
  # The image uses the host's sources (same snapshot, updates and security suites).
  if [ -r /etc/apt/sources.list.d/debian.sources ]; then
    rm -f "$rootfs/etc/apt/sources.list"
    cp /etc/apt/sources.list.d/debian.sources "$rootfs/etc/apt/sources.list.d/debian.sources"
  fi
  # Slim like Debian's -slim images: no docs, man pages or translations, now or later.
  cat >"$rootfs/etc/dpkg/dpkg.cfg.d/hsusim-slim" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
path-exclude /usr/share/lintian/*
EOF
  cat >"$rootfs/etc/apt/apt.conf.d/90hsusim" <<'EOF'
APT::Install-Recommends "false";
APT::Install-Suggests "false";
Acquire::Languages "none";
EOF
  find "$rootfs/usr/share/doc" -mindepth 2 ! -name copyright ! -type d -delete 2>/dev/null
  rm -rf "$rootfs"/usr/share/man/* "$rootfs"/usr/share/info/* "$rootfs"/var/lib/apt/lists/* \
    "$rootfs"/var/cache/apt/*.bin "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/log/*.log
  find "$rootfs/usr/share/locale" -mindepth 1 -maxdepth 1 ! -name locale.alias -exec rm -rf {} + 2>/dev/null
  tar -C "$rootfs" -c . | podman import -q - localhost/bookworm-base >/dev/null
  local rc=$?
  rm -rf "$rootfs"
  [ $rc -eq 0 ] || { echo "podman-env: podman import failed" >&2; return 1; }
  echo "podman-env: base image made in $(( $(date +%s) - t0 )) s" >&2
}

hsusim_podman_setup || { echo "podman-env: cannot set up $HSUSIM_PODMAN_DIR" >&2; return 1 2>/dev/null || exit 1; }
hsusim_podman_base || { return 1 2>/dev/null || exit 1; }

# Executed rather than sourced: run the given command in this environment.
if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  if [ "${1:-}" = "--base-only" ] || [ $# -eq 0 ]; then
    echo "CONTAINERS_CONF=$CONTAINERS_CONF"
    echo "CONTAINERS_STORAGE_CONF=$CONTAINERS_STORAGE_CONF"
    echo "TMPDIR=$TMPDIR"
    exit 0
  fi
  exec "$@"
fi
