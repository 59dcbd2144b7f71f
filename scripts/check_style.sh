#!/usr/bin/env bash
# Style check of the C++ sources against .clang-format and (with --tidy) .clang-tidy.
# Usage: scripts/check_style.sh [--all] [--base REF] [--tidy] [--build DIR] [FILE...]
#   (default)   the .cpp/.hpp files of common/ services/ tests/ changed since the merge base with
#               REF (default main), committed or not
#   --all       every such file of the repository
#   FILE...     these files
#   --tidy      also clang-tidy the changed .cpp files of common/ and services/ (their headers
#               through HeaderFilterRegex), with DIR/compile_commands.json (default build; slow:
#               about a minute per file on a busy 2-core host)
# Exit code 0 when everything passes, 1 when a file needs formatting or has a clang-tidy warning,
# 2 on a usage error. `clang-format -i FILE` applies the format.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root" || exit 2
all=0 tidy=0 base=main build=build files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --all) all=1; shift ;;
    --tidy) tidy=1; shift ;;
    --base) base="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    -h | --help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "check_style: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) files+=("$1"); shift ;;
  esac
done
command -v clang-format >/dev/null || { echo "check_style: clang-format is not installed (apt-get install clang-format)" >&2; exit 2; }

sources() { grep -E '^(common|services|tests)/.*\.(cpp|hpp)$' || true; }
if [ ${#files[@]} -eq 0 ]; then
  if [ $all = 1 ]; then
    mapfile -t files < <(git ls-files | sources)
  else
    mb=$(git merge-base HEAD "$base" 2>/dev/null) ||
      { echo "check_style: no merge base with '$base' (use --base REF or --all)" >&2; exit 2; }
    mapfile -t files < <({ git diff --name-only --diff-filter=d "$mb"; git ls-files --others --exclude-standard; } |
      sort -u | sources)
  fi
fi
[ ${#files[@]} -gt 0 ] || { echo "check_style: no C++ file to check"; exit 0; }

status=0
bad=0
for f in "${files[@]}"; do
  clang-format --dry-run -Werror "$f" 2>/dev/null || { echo "check_style: $f needs clang-format -i"; bad=$((bad + 1)); }
done
[ $bad = 0 ] || status=1
echo "check_style: clang-format: $((${#files[@]} - bad)) of ${#files[@]} files formatted"

if [ $tidy = 1 ]; then
  command -v clang-tidy >/dev/null || { echo "check_style: clang-tidy is not installed (apt-get install clang-tidy)" >&2; exit 2; }
  [ -f "$build/compile_commands.json" ] ||
    { echo "check_style: $build/compile_commands.json is missing (cmake --preset default)" >&2; exit 2; }
  n=0 warned=0
  for f in "${files[@]}"; do
    case "$f" in common/*.cpp | services/*.cpp) ;; *) continue ;; esac
    n=$((n + 1))
    out=$(nice clang-tidy -p "$build" --quiet "$f" 2>/dev/null)
    if [ -n "$out" ]; then echo "$out"; warned=$((warned + 1)); fi
  done
  [ $warned = 0 ] || status=1
  echo "check_style: clang-tidy: $((n - warned)) of $n files without a warning"
fi
exit $status
