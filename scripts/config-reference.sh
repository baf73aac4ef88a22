#!/usr/bin/env bash
# Regenerates the configuration reference in docs/operators-guide.md (the block between the
# config-reference markers) from `deltamapd config/deltamapd/robot-serial.yaml --print-config`.
# Usage: scripts/config-reference.sh BUILD_DIR [--check]   (--check: exit 1 if it is stale)
set -euo pipefail
build=$(cd "${1:?usage: config-reference.sh BUILD_DIR [--check]}" && pwd)
check=${2:-}
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
guide="$repo/docs/operators-guide.md"
cd "$repo"  # print-config shows paths relative to the working directory
config=$("$build/bin/deltamapd" config/deltamapd/robot-serial.yaml --print-config)
new=$(mktemp)
trap 'rm -f "$new"' EXIT
CONFIG="$config" awk '
  /<!-- config-reference:begin -->/ { print; print "```yaml"; print ENVIRON["CONFIG"]; print "```"; skip = 1; next }
  /<!-- config-reference:end -->/ { skip = 0 }
  !skip { print }
' "$guide" >"$new"
if [ "$check" = --check ]; then
  if ! cmp -s "$new" "$guide"; then
    echo "docs/operators-guide.md: the configuration reference is stale; run" \
      "scripts/config-reference.sh $1" >&2
    diff -u "$guide" "$new" | head -40 >&2 || true
    exit 1
  fi
  echo "docs/operators-guide.md: configuration reference is current"
  exit 0
fi
cp "$new" "$guide"
echo "docs/operators-guide.md: configuration reference regenerated"
