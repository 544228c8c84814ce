#!/usr/bin/env bash
# Creates (once) a Python venv with the peers `lifelong bench agents --peers` runs beside our
# agents in the same command: Stable-Baselines3, sb3-contrib and torch from PyPI
# (scripts/peer-requirements.txt). Reused while the requirements are unchanged.
#   usage: scripts/peers.sh     prints the venv's python
# Environment: LIFELONG_PEERS_VENV (default /var/tmp/lifelong-peers-venv)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
venv=${LIFELONG_PEERS_VENV:-/var/tmp/lifelong-peers-venv}
reqs="$here/scripts/peer-requirements.txt"
stamp="$venv/.lifelong-requirements.sha256"
want=$(sha256sum "$reqs" | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "peers: creating $venv (torch, Stable-Baselines3, sb3-contrib: several minutes on a cold pip cache)" >&2
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r "$reqs" >&2
  "$venv/bin/pip" freeze --disable-pip-version-check > "$venv/.lifelong-freeze.txt"
  echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
