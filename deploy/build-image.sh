#!/usr/bin/env bash
# build-image.sh: builds the hsusim image (deploy/Containerfile) with podman, cache-friendly.
#
# Usage: deploy/build-image.sh [SOURCE_DIR] [TAG]   (defaults: this repository, localhost/hsusim:latest)
#
# The podman environment and the debootstrapped base image come from deploy/podman-env.sh.
# The build context is a staged copy of only the files the Containerfile copies, with modes and
# modification times normalised: a context taken straight from a checkout missed podman's COPY
# cache here (file metadata differs between clones), which redoes the ~100 s dependency layer
# and the compile. With the staged context a layer is rebuilt only when the content
# of what it copies changes, and podman build is skipped when the image was built from this
# very context (a record of its sha256 beside the image store). Prints the image id; the
# build log goes to $HSUSIM_BUILD_LOG (default $HSUSIM_PODMAN_DIR/tmp/build.log).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
SRC=$(cd "${1:-$here/..}" && pwd)
TAG=${2:-localhost/hsusim:latest}
# shellcheck source=podman-env.sh
source "$here/podman-env.sh"
# One build at a time per podman folder: two tests building at once (ctest -j2, a fresh clone
# whose sources the image has not seen) raced on the tag and on the removal of the superseded
# image, and one failed. The second now waits, then finds the first one's record and skips.
mkdir -p "$HSUSIM_PODMAN_DIR/tmp"
exec 9>"$HSUSIM_PODMAN_DIR/tmp/build-image.lock"
flock 9

# One context per run (runs may overlap); the layer cache is keyed on content, not on this path.
ctx=$(mktemp -d "$HSUSIM_PODMAN_DIR/tmp/context.XXXXXX")
trap 'rm -rf "$ctx"' EXIT
mkdir -p "$ctx/deploy" "$ctx/tests" "$ctx/bench"
for p in CMakeLists.txt core api cli server schema web; do
  cp -R "$SRC/$p" "$ctx/$p"
done
cp "$SRC/tests/CMakeLists.txt" "$ctx/tests/"
cp "$SRC/bench/CMakeLists.txt" "$ctx/bench/"
cp "$SRC/deploy/install-deps.sh" "$SRC/deploy/Containerfile" "$SRC/deploy/containerignore" "$ctx/deploy/"
# No build trees or editor leftovers inside the copied folders.
find "$ctx" \( -name 'build*' -type d -prune -o -name '*.o' -o -name '*~' -o -name '.*.swp' \) -exec rm -rf {} + 2>/dev/null || true
find "$ctx" -exec touch -h -d @1000000000 {} +
chmod -R u=rwX,go=rX "$ctx"

log=${HSUSIM_BUILD_LOG:-$HSUSIM_PODMAN_DIR/tmp/build.log}
old_id=$(podman image inspect --format '{{.Id}}' "$TAG" 2>/dev/null || true)
# The same context (content and names), Containerfile and base image as the build that made
# the image TAG now has: that image is this build's result. Even with every layer cached,
# `podman build` took 53 s here at load 20 (it checks each of its 26 steps' cache, hashing
# every COPY's files); this check takes a second. The record is a file in the podman folder,
# not a label: a label given to `podman build` would be part of the image and change with
# every source change.
base_id=$(podman image inspect --format '{{.Id}}' localhost/bookworm-base)
sum=$( (cd "$ctx" && find . -type f -print0 | LC_ALL=C sort -z | xargs -0 sha256sum; echo "$base_id") |
  sha256sum | cut -d' ' -f1)
record="$HSUSIM_PODMAN_DIR/tmp/built.$(printf '%s' "$TAG" | tr -c 'A-Za-z0-9.-' _)"
if [ -n "$old_id" ] && [ -r "$record" ] && [ "$(cat "$record")" = "$sum $old_id" ]; then
  echo "build-image: $TAG ($old_id) was built from this context" >"$log"
  echo "$old_id"
  exit 0
fi
if ! podman build --format docker --layers --ignorefile "$ctx/deploy/containerignore" \
     -f "$ctx/deploy/Containerfile" -t "$TAG" "$ctx" >"$log" 2>&1; then
  tail -40 "$log" >&2
  echo "build-image: podman build failed (log: $log)" >&2
  exit 1
fi
new_id=$(podman image inspect --format '{{.Id}}' "$TAG")
echo "$sum $new_id" >"$record"
# Keep the build stage's last image tagged (TAG-build) so that removing superseded images never
# reaches into the build stage's chain. No `podman image prune`: buildah's layer cache is found
# through the untagged intermediate images, and pruning them (tried) throws the ~1.4 GB
# dependency layer's cache away. A source change adds about 20 MB of layers.
build_id=$(grep -B1 -E '^\[2/2\] STEP 1/' "$log" | sed -n 's/^--> \([0-9a-f]\{6,\}\).*/\1/p' | tail -1)
if [ -n "$build_id" ]; then podman tag "$build_id" "${TAG%:*}-build:latest" >/dev/null 2>&1 || true; fi
if [ -n "$old_id" ] && [ "$old_id" != "$new_id" ]; then podman rmi "$old_id" >/dev/null 2>&1 || true; fi
echo "$new_id"
