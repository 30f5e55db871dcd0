#!/usr/bin/env bash
# Checks the Debian package that build-deb.sh made, as CI does:
#  - its contents are what the robot needs, at the FHS paths;
#  - the binary needs no symbol newer than GLIBC_2.27 and runs from the unpacked tree
#    (`--version`, `weights verify` against the packaged weights, the service booting its networks
#    and waiting, bounded, for a bridge that is not there);
#  - `systemd-analyze verify` accepts the unit in that tree;
#  - with --install (root, a scratch machine: CI): install, upgrade to a newer version over an
#    edited config, remove and purge for real, checking what each leaves.
#
#   packaging/check-deb.sh target/deb/invigorate_0.1.0_amd64.deb [--install]
set -euo pipefail
deb="$1"
install_too="${2:-}"
fail() { echo "check-deb: $*" >&2; exit 1; }
[ -f "$deb" ] || fail "$deb: no such package"

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

dpkg-deb --info "$deb" | sed 's/^/  /'
dpkg-deb --contents "$deb" | awk '{print $NF}' | sed 's|^\./|/|' > "$scratch/contents"
for path in /usr/bin/invigorate /etc/invigorate/robot.toml /lib/systemd/system/invigorate.service \
  /usr/share/invigorate/weights/manifest.toml /usr/share/invigorate/weights/nanodet-coco.safetensors \
  /usr/share/invigorate/weights/gnet.safetensors /usr/share/invigorate/weights/glove-6b-50d-top.safetensors \
  /usr/share/invigorate/weights/rnet.safetensors /usr/share/invigorate/weights/efficientnet-lite0.safetensors \
  /usr/share/invigorate/config/appliance.toml \
  /usr/share/invigorate/zenoh-credentials.sh /usr/share/invigorate/config/zenoh-bridge-ros1.json5 \
  /usr/share/doc/invigorate/copyright /usr/share/doc/invigorate/THIRD-PARTY-NOTICES.md; do
  grep -qx "$path" "$scratch/contents" || fail "$deb lacks $path"
done
[ "$(dpkg-deb --field "$deb" Architecture)" = amd64 ] || fail "not amd64"
# (Listed whole first: grep -q would end the pipe early, and pipefail would count tar's SIGPIPE.)
control=$(dpkg-deb --ctrl-tarfile "$deb" | tar -t)
grep -qx './conffiles' <<< "$control" || fail "no conffiles"
echo "check-deb: contents: $(wc -l < "$scratch/contents") paths, every expected one present"

root="$scratch/root"
dpkg-deb -x "$deb" "$root"
bin="$root/usr/bin/invigorate"
newest=$(objdump -T "$bin" | grep -o 'GLIBC_[0-9.]*' | sed 's/GLIBC_//' | sort -uV | tail -1)
[ "$(printf '%s\n2.27\n' "$newest" | sort -V | tail -1)" = 2.27 ] ||
  fail "the binary needs GLIBC_$newest, newer than Ubuntu 18.04's 2.27"
echo "check-deb: newest glibc symbol GLIBC_$newest (Ubuntu 18.04 has 2.27)"
"$bin" --version
# With no --manifest it reads the package's weights beside the binary: ../share/invigorate/weights.
out=$(env -u INVIGORATE_WEIGHTS "$bin" weights verify)
echo "$out"
case "$out" in
  "$root/usr/share/invigorate/weights/manifest.toml: "*" weight files verified") ;;
  *) fail "weights verify did not read the packaged manifest: $out" ;;
esac

# The service from the unpacked tree: it boots the packaged networks, tells a listening service
# manager what it waits for, and gives up on the absent bridge within its bound, failing.
# The logins as postinst makes them, from the unpacked tree, into the scratch folder.
"$root/usr/share/invigorate/zenoh-credentials.sh" "$scratch/zenoh" \
  "$root/usr/share/invigorate/config/zenoh-bridge-ros1.json5"
[ "$(cut -d: -f1 "$scratch/zenoh/users" | tr '\n' ' ')" = "bridge speech monitor " ] || fail "users: $(cut -d: -f1 "$scratch/zenoh/users")"
grep -q "password: \"$(sed -n 's/^bridge://p' "$scratch/zenoh/users")\"" "$scratch/zenoh/bridge.json5" ||
  fail "bridge.json5 does not carry the bridge's password"
sed -e 's|^log_dir = .*|log_dir = "'"$scratch"'/logs"|' -e 's|^bridge_wait_ms = .*|bridge_wait_ms = 3000|' \
  -e 's|^listen = \["tcp/0.0.0.0:7447"\]|listen = ["tcp/127.0.0.1:17564"]|' \
  -e 's|^users_file = .*|users_file = "'"$scratch"'/zenoh/users"|' \
  "$root/etc/invigorate/robot.toml" > "$scratch/robot.toml"
grep -q '^listen = \["tcp/127.0.0.1:17564"\]' "$scratch/robot.toml" || fail "robot.toml's listen line changed"
python3 - "$scratch" "$bin" <<'EOF'
import os, socket, subprocess, sys
scratch, binary = sys.argv[1], sys.argv[2]
path = os.path.join(scratch, "notify.sock")
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(path)
s.settimeout(0.2)
env = dict(os.environ, NOTIFY_SOCKET=path)
env.pop("INVIGORATE_WEIGHTS", None)
import time
t0 = time.monotonic()
booted = None
p = subprocess.Popen([binary, "service", "--config", os.path.join(scratch, "robot.toml")],
                     env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
heard = []
while p.poll() is None:
    try:
        heard.append(s.recv(4096).decode())
        if booted is None and heard[-1] == "STATUS=opening the Zenoh session":
            booted = time.monotonic() - t0
    except socket.timeout:
        pass
out, err = p.communicate()
statuses = [m for m in heard if m.startswith("STATUS=")]
assert p.returncode == 1, (p.returncode, out, err)
assert "READY=1" not in heard, heard
assert any(m.startswith("STATUS=booting: verifying") and "/usr/share/invigorate/weights" in m for m in statuses), statuses
assert any("no Zenoh peer or router" in m or "waiting for the bridge" in m for m in statuses), statuses
assert "no bridge within 3000 ms" in err, err
assert booted is not None, heard
print(f"check-deb: the unpacked service verified and warmed up its networks in {booted:.2f} s "
      "(process start to opening Zenoh), then gave up on the absent bridge:")
print("  " + statuses[-1])
EOF

# The unit, its ExecStart pointed into the unpacked tree. systemd-analyze only warns (exit 0) on an
# unknown key or a bad value, so any word from it fails the check.
verify_unit() {
  local said
  said=$(SYSTEMD_LOG_LEVEL=notice systemd-analyze verify "$1" 2>&1) || fail "systemd-analyze verify $1: $said"
  [ -z "$said" ] || fail "systemd-analyze verify $1 warns: $said"
}
mkdir -p "$scratch/unit"
sed "s|^ExecStart=/usr/bin/invigorate |ExecStart=$bin |" "$root/lib/systemd/system/invigorate.service" \
  > "$scratch/unit/invigorate.service"
grep -q "^ExecStart=$bin service" "$scratch/unit/invigorate.service" || fail "the unit's ExecStart is not /usr/bin/invigorate"
verify_unit "$scratch/unit/invigorate.service"
echo "check-deb: systemd-analyze verify accepts invigorate.service"

if [ "$install_too" = "--install" ]; then
  [ "$(id -u)" = 0 ] || fail "--install needs root (a scratch machine)"
  ! dpkg -s invigorate >/dev/null 2>&1 || fail "invigorate is installed already: not a scratch machine"
  dpkg -i "$deb"
  getent passwd invigorate >/dev/null || fail "install made no invigorate user"
  [ "$(stat -c %U /var/log/invigorate)" = invigorate ] || fail "/var/log/invigorate is not the service's"
  verified=$(env -u INVIGORATE_WEIGHTS /usr/bin/invigorate weights verify)
  case "$verified" in
    "/usr/share/invigorate/weights/manifest.toml: "*" weight files verified") ;;
    *) fail "the installed binary does not verify the installed weights: $verified" ;;
  esac
  verify_unit /lib/systemd/system/invigorate.service
  z=/etc/invigorate/zenoh
  [ "$(stat -c '%a %G' "$z/users")" = "640 invigorate" ] || fail "$z/users: $(stat -c '%a %U:%G' "$z/users")"
  [ "$(stat -c '%a %U' "$z/bridge.json5")" = "600 root" ] || fail "$z/bridge.json5: $(stat -c '%a %U' "$z/bridge.json5")"
  logins=$(cat "$z/users" "$z/bridge.json5" | sha256sum)
  # The person edits the config; an upgrade to a newer version (this package repacked as one)
  # keeps the edit.
  sed -i 's|^max_log_mb = .*|max_log_mb = 512|' /etc/invigorate/robot.toml
  dpkg-deb -R "$deb" "$scratch/next"
  next="$(dpkg-deb --field "$deb" Version)+check1"
  sed -i "s/^Version: .*/Version: $next/" "$scratch/next/DEBIAN/control"
  dpkg-deb --root-owner-group -Zgzip -z1 --build "$scratch/next" "$scratch/next.deb" >/dev/null
  dpkg -i "$scratch/next.deb"
  [ "$(dpkg-query -W -f='${Version}' invigorate)" = "$next" ] || fail "the upgrade did not take"
  grep -qx 'max_log_mb = 512' /etc/invigorate/robot.toml || fail "the upgrade lost the edited config"
  getent passwd invigorate >/dev/null || fail "the upgrade lost the user"
  [ "$(cat "$z/users" "$z/bridge.json5" | sha256sum)" = "$logins" ] || fail "the upgrade changed the Zenoh logins"
  dpkg -r invigorate
  [ ! -e /usr/bin/invigorate ] && [ ! -e /lib/systemd/system/invigorate.service ] || fail "remove left files"
  [ -f /etc/invigorate/robot.toml ] && getent passwd invigorate >/dev/null ||
    fail "remove took the config or the user (purge does that)"
  dpkg -P invigorate
  [ ! -e /etc/invigorate/robot.toml ] && [ ! -e /var/log/invigorate ] && [ ! -e "$z" ] ||
    fail "purge left the config, the logs or the Zenoh logins"
  ! getent passwd invigorate >/dev/null || fail "purge left the invigorate user"
  echo "check-deb: install (Zenoh logins made, modes right), upgrade over an edited config (logins kept), remove and purge leave what they should"
fi
echo "check-deb: $deb passes"
