#!/usr/bin/env bash
# Applies .clang-format to every C++ file the repository tracks (CI checks it with --dry-run).
set -euo pipefail
cd "$(dirname "$0")/.."
git ls-files '*.cpp' '*.hpp' '*.h' | xargs clang-format -i
