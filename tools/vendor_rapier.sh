#!/usr/bin/env bash
# Rebuilds vendor/rapier3d: the published rapier3d crate from crates.io plus
# the patches in patches/rapier3d/, applied in name order.
#
#   tools/vendor_rapier.sh          rewrite vendor/rapier3d
#   tools/vendor_rapier.sh --check  rebuild in a scratch folder and fail if it
#                                   differs from vendor/rapier3d (CI runs this)
#
# The crate comes from cargo's local cache, where cargo puts it first if it
# is not there yet; its SHA-256 must match the one crates.io published (below).
set -euo pipefail
shopt -s nullglob
cd "$(dirname "$0")/.."

NAME=rapier3d
VERSION=0.36.1
SHA256=033e2edc815d61ab97bd74ed5d1cbea5ebe575218774a7cfedbd3551f0033317
PATCHES=patches/$NAME
DEST=vendor/$NAME

check=0
case "${1:-}" in
  --check) check=1 ;;
  "") ;;
  *) echo "usage: $0 [--check]" >&2; exit 2 ;;
esac

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

crate="$scratch/$NAME-$VERSION.crate"
cached() {
  local found=("${CARGO_HOME:-$HOME/.cargo}"/registry/cache/*/"$NAME-$VERSION.crate")
  if [ ${#found[@]} -gt 0 ]; then echo "${found[0]}"; fi
}
if [ -z "$(cached)" ]; then
  # Not in cargo's cache yet (a fresh machine): let cargo download it.
  mkdir -p "$scratch/fetch/src"
  printf '[package]\nname = "fetch"\nversion = "0.0.0"\nedition = "2021"\n[dependencies]\n%s = "=%s"\n' \
    "$NAME" "$VERSION" > "$scratch/fetch/Cargo.toml"
  touch "$scratch/fetch/src/lib.rs"
  cargo fetch --quiet --manifest-path "$scratch/fetch/Cargo.toml"
fi
cp "$(cached)" "$crate"
echo "$SHA256  $crate" | sha256sum --check --quiet

tar -xzf "$crate" -C "$scratch"
tree="$scratch/$NAME-$VERSION"
patches=("$PATCHES"/*.patch)
for p in "${patches[@]}"; do
  patch -d "$tree" -p1 --quiet --no-backup-if-mismatch --forward < "$p" \
    || { echo "$p does not apply to $NAME $VERSION" >&2; exit 1; }
done

if [ "$check" = 1 ]; then
  if ! diff -r "$tree" "$DEST" > "$scratch/diff"; then
    cat "$scratch/diff" >&2
    echo "$DEST differs from $NAME $VERSION + $PATCHES (run $0)" >&2
    exit 1
  fi
  echo "$DEST = $NAME $VERSION + ${#patches[@]} patches"
else
  rm -rf "$DEST"
  mkdir -p "$(dirname "$DEST")"
  cp -r "$tree" "$DEST"
  echo "wrote $DEST from $NAME $VERSION + ${#patches[@]} patches"
fi
