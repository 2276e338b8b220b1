#!/usr/bin/env bash
# Runs .clang-tidy's checks over the project's C++ sources (or the files given), using the
# compile commands of a build dir (default build; configured here with
# CMAKE_EXPORT_COMPILE_COMMANDS if it has none). Slow: about 5-10 s of CPU per file.
#   tools/tidy.sh                      every tracked .cpp
#   tools/tidy.sh model/core/src/*.cpp  just these
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${OCC4D_BUILD_DIR:-build}
if [ ! -f "$BUILD/compile_commands.json" ]; then
  cmake -S . -B "$BUILD" -DCMAKE_EXPORT_COMPILE_COMMANDS=ON >/dev/null
fi
if [ $# -gt 0 ]; then files=("$@"); else mapfile -t files < <(git ls-files '*.cpp'); fi
# Generated sources and files no target compiles (fuzz targets without OCC4D_FUZZ) are skipped.
n=0 failed=0
for f in "${files[@]}"; do
  grep -q "\"file\": \"$PWD/$f\"" "$BUILD/compile_commands.json" || continue
  n=$((n + 1))
  printf '\rtidy %d/%d %s\033[K' "$n" "${#files[@]}" "$f" >&2
  clang-tidy -p "$BUILD" --quiet "$f" 2>/dev/null || failed=$((failed + 1))
done
echo >&2
echo "tidy: $n files checked, $failed with findings"
[ "$failed" -eq 0 ]
