#!/usr/bin/env bash
# The vendored ros2-client (patches/ros2-client) is the published 0.12.1 with exactly the changes
# in patches/ros2-client.diff: undoing the diff on a copy of the tree gives back the published
# files, byte for byte (patches/ros2-client.published.sha256, taken from the crate whose SHA-256,
# 1fe08f96...7f031, crates.io's index lists for 0.12.1). No network needed. To offer the patch
# upstream, apply patches/ros2-client.diff to ros2-client 0.12.1 with `git apply`.
set -euo pipefail
cd "$(dirname "$0")/.."
tree=patches/ros2-client
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
(cd "$tree" && find . -type f ! -name PATCH.md | sed 's|^\./||' | sort) > "$work/files"
# Every file of the tree (but PATCH.md) is a published one, and the other way round.
if ! diff <(awk '{print $2}' patches/ros2-client.published.sha256 | sort) "$work/files" > "$work/lists"; then
  echo "check_ros2_client_patch: the tree's files are not the published ones (< published only, > tree only):" >&2
  cat "$work/lists" >&2
  exit 1
fi
mkdir "$work/copy"
tar -C "$tree" -cf - -T "$work/files" | tar -C "$work/copy" -xf -
if ! (cd "$work/copy" && git apply -R --whitespace=nowarn "$OLDPWD/patches/ros2-client.diff"); then
  echo "check_ros2_client_patch: patches/ros2-client.diff does not undo on $tree: the tree has changes the diff does not hold" >&2
  exit 1
fi
if ! (cd "$work/copy" && sha256sum --quiet -c "$OLDPWD/patches/ros2-client.published.sha256"); then
  echo "check_ros2_client_patch: with the diff undone, the files above differ from ros2-client 0.12.1 as published" >&2
  exit 1
fi
echo "check_ros2_client_patch: $tree is ros2-client 0.12.1 plus patches/ros2-client.diff ($(grep -c '^diff ' patches/ros2-client.diff) files changed)"
