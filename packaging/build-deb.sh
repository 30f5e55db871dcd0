#!/usr/bin/env bash
# The Debian package for the Fetch's computer: Ubuntu 18.04 (glibc 2.27) or 20.04, x86_64.
# The release binary is built by cargo-zigbuild against glibc 2.27, ruckig's bundled C++ included;
# the package holds it, the weights, the config and the systemd unit. Registry packages only:
# ziglang and cargo-zigbuild from PyPI, into a virtual environment under target/.
#
#   packaging/build-deb.sh [OUT_DIR]      # default target/deb; the last line printed is the .deb
#   packaging/build-deb.sh --tools-only   # only install ziglang and cargo-zigbuild (CI fetches early)
set -euo pipefail
cd "$(dirname "$0")/.."

tools_only=false
if [ "${1:-}" = --tools-only ]; then
  tools_only=true
  shift
fi
out="${1:-target/deb}"
ziglang=0.17.0
zigbuild=0.24.0
target=x86_64-unknown-linux-gnu
glibc=2.27

venv=target/zig-venv
have=$("$venv/bin/cargo-zigbuild" --version 2>/dev/null || true)
if [ "$have" != "cargo-zigbuild $zigbuild" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "ziglang==$ziglang" "cargo-zigbuild==$zigbuild"
fi
export PATH="$PWD/$venv/bin:$PATH"
if $tools_only; then
  exit 0
fi
cargo zigbuild --release --locked -p invigorate --target "$target.$glibc"
bin="${CARGO_TARGET_DIR:-target}/$target/release/invigorate"

# What the binary needs from the system: glibc's libraries (libc6) and the unwinder (libgcc1).
depends="libc6 (>= $glibc), adduser"
for lib in $(objdump -p "$bin" | awk '/NEEDED/ {print $2}'); do
  case "$lib" in
    libc.so.6 | libm.so.6 | libdl.so.2 | libpthread.so.0 | librt.so.1 | ld-linux-x86-64.so.2) ;;
    libgcc_s.so.1) depends="$depends, libgcc1 | libgcc-s1" ;;
    libstdc++.so.6) depends="$depends, libstdc++6" ;;
    *) echo "build-deb: $bin needs $lib, which no dependency here provides" >&2; exit 1 ;;
  esac
done
newest=$(objdump -T "$bin" | grep -o 'GLIBC_[0-9.]*' | sed 's/GLIBC_//' | sort -uV | tail -1)
if [ "$(printf '%s\n%s\n' "$newest" "$glibc" | sort -V | tail -1)" != "$glibc" ]; then
  echo "build-deb: $bin needs GLIBC_$newest, newer than the Fetch's $glibc" >&2
  exit 1
fi

version=$(sed -n 's/^version = "\(.*\)"$/\1/p' Cargo.toml | head -1)
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
root="$stage/invigorate_${version}_amd64"

install -D -m 0755 "$bin" "$root/usr/bin/invigorate"
strip --strip-debug "$root/usr/bin/invigorate"
for f in weights/manifest.toml weights/*.safetensors; do
  install -D -m 0644 "$f" "$root/usr/share/invigorate/$f"
done
for f in config/*.toml config/*.json config/*.json5; do
  install -D -m 0644 "$f" "$root/usr/share/invigorate/$f"
done
install -D -m 0644 config/robot.toml "$root/etc/invigorate/robot.toml"
install -D -m 0755 packaging/zenoh-credentials.sh "$root/usr/share/invigorate/zenoh-credentials.sh"
install -D -m 0644 packaging/invigorate.service "$root/lib/systemd/system/invigorate.service"
install -D -m 0644 README.md "$root/usr/share/doc/invigorate/README.md"
install -D -m 0644 THIRD-PARTY-NOTICES.md "$root/usr/share/doc/invigorate/THIRD-PARTY-NOTICES.md"
{
  echo "invigorate $version: MIT OR Apache-2.0 (the weights' and data's licences: THIRD-PARTY-NOTICES.md)"
  echo
  cat LICENSE-MIT
  echo
  cat LICENSE-APACHE
} > "$root/usr/share/doc/invigorate/copyright"

mkdir -p "$root/DEBIAN"
install -m 0644 packaging/debian/conffiles "$root/DEBIAN/conffiles"
for s in postinst prerm postrm; do
  install -m 0755 "packaging/debian/$s" "$root/DEBIAN/$s"
done
cat > "$root/DEBIAN/control" <<EOF
Package: invigorate
Version: $version
Architecture: amd64
Maintainer: invigorate developers <invigorate@localhost>
Installed-Size: $(du -sk --exclude=DEBIAN "$root" | cut -f1)
Depends: $depends
Section: misc
Priority: optional
Description: hands a person the object they ask for from a cluttered table (Fetch robot)
 The invigorate appliance: grounds a spoken request in the Fetch's head camera, asks short
 questions while pointing when asking is worth it, removes what lies on top and grasps the
 target. Runs as the systemd service invigorate.service over zenoh-bridge-ros1.
EOF

# The same sources give the same bytes: file times from the last commit.
export SOURCE_DATE_EPOCH="${SOURCE_DATE_EPOCH:-$(git log -1 --format=%ct 2>/dev/null || echo 0)}"
find "$root" -exec touch -h -d "@$SOURCE_DATE_EPOCH" {} +
mkdir -p "$out"
deb="$out/invigorate_${version}_amd64.deb"
dpkg-deb --root-owner-group -Zxz --build "$root" "$deb" >/dev/null
echo "build-deb: $bin needs glibc $newest at most; depends: $depends"
echo "$deb"
