#!/usr/bin/env bash
# Applies .clang-format to every C++ file the repository tracks, and to new ones not yet added
# (CI checks the tracked ones with --dry-run; a new file formatted only after `git add` slipped by).
set -euo pipefail
cd "$(dirname "$0")/.."
git ls-files --cached --others --exclude-standard '*.cpp' '*.hpp' '*.h' | xargs clang-format -i
