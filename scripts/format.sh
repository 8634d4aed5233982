#!/usr/bin/env bash
# Formats the workspace's C++ with clang-format (.clang-format at the root).
#   ./scripts/format.sh           rewrite files in place
#   ./scripts/format.sh --check   list files that differ and exit 1 (what CI runs)
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files --cached --others --exclude-standard -- 'src/*.cpp' 'src/*.hpp' 'src/*.h')
[ ${#files[@]} -gt 0 ] || exit 0
case "${1:-}" in
  --check)
    if ! clang-format --dry-run --Werror "${files[@]}" 2>/tmp/format-check.$$; then
      grep -E '^[^ ].*: (error|warning):' /tmp/format-check.$$ | cut -d: -f1 | sort -u | sed 's/^/needs formatting: /' >&2
      rm -f /tmp/format-check.$$
      echo "format.sh: run ./scripts/format.sh to fix" >&2
      exit 1
    fi
    rm -f /tmp/format-check.$$
    echo "format.sh: ${#files[@]} files formatted"
    ;;
  "") clang-format -i "${files[@]}" ;;
  *) echo "usage: $0 [--check]" >&2; exit 2 ;;
esac
