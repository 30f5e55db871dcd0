#!/bin/sh
# Generates the robot's Zenoh credentials once: DIR/users (user:password lines for the bridge, the
# speech peer and monitors; read by `invigorate service`) and DIR/bridge.json5 (zenoh-bridge-ros1's
# config from TEMPLATE, with the bridge's password). Leaves existing files alone, so an upgrade keeps
# the passwords. Usage: zenoh-credentials.sh DIR TEMPLATE
set -eu
dir="$1"
template="$2"
[ -f "$template" ] || { echo "zenoh-credentials: no template $template" >&2; exit 1; }
[ -e "$dir/users" ] && exit 0
umask 077
mkdir -p "$dir"
password() { head -c 18 /dev/urandom | base64 | tr '+/' '-_'; }
bridge=$(password)
printf 'bridge:%s\nspeech:%s\nmonitor:%s\n' "$bridge" "$(password)" "$(password)" > "$dir/users.new"
sed "s|@BRIDGE_PASSWORD@|$bridge|" "$template" > "$dir/bridge.json5.new"
# The service (user invigorate) reads the users; only root reads the bridge's password.
if getent group invigorate >/dev/null 2>&1; then
  chgrp invigorate "$dir" "$dir/users.new"
  chmod 0750 "$dir"
  chmod 0640 "$dir/users.new"
fi
mv "$dir/bridge.json5.new" "$dir/bridge.json5"
mv "$dir/users.new" "$dir/users"
