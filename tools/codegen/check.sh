#!/usr/bin/env bash
# Exit 1 if r4pin/_generated/r4_tree_terms.py is not what the generator emits now
# (regenerates into a temporary file with regenerate.sh, then compares). See README.md.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
committed="$here/../../r4pin/_generated/r4_tree_terms.py"
fresh="$(mktemp --suffix=.py)"
trap 'rm -f "$fresh"' EXIT
"$here/regenerate.sh" "$fresh"
if diff -u "$committed" "$fresh" > "$fresh.diff"; then
  rm -f "$fresh.diff"
  echo "check.sh: r4pin/_generated/r4_tree_terms.py is up to date"
else
  head -40 "$fresh.diff" >&2
  rm -f "$fresh.diff"
  echo "check.sh: r4pin/_generated/r4_tree_terms.py differs from the generator's output; run tools/codegen/regenerate.sh" >&2
  exit 1
fi
