#!/usr/bin/env bash
# Lists the C++ files whose formatting differs from .clang-format (clang-format 14), with the number
# of lines that would change; exits 1 when any differ. Not for: reformatting (it never writes a file;
# run `clang-format -i FILE` yourself on the files you own).
#   scripts/check_format.sh               every tracked .h/.cc/.cpp file
#   scripts/check_format.sh --change [REV]  only the files changed since REV (default HEAD), untracked included
#   scripts/check_format.sh FILE...       just these files
# CLANG_FORMAT=/path/to/clang-format picks another binary (default /usr/bin/clang-format).
set -euo pipefail
cd "$(dirname "$0")/.."
CLANG_FORMAT=${CLANG_FORMAT:-/usr/bin/clang-format}
command -v "$CLANG_FORMAT" >/dev/null || { echo "check_format: $CLANG_FORMAT not found (apt-get install clang-format)" >&2; exit 2; }
is_cpp() { [[ $1 =~ \.(h|cc|cpp)$ ]]; }
files=()
if [[ ${1:-} == --change ]]; then
  base=${2:-HEAD}
  while IFS= read -r f; do is_cpp "$f" && [[ -f $f ]] && files+=("$f"); done < <(
    git diff --name-only "$base" --; git ls-files --others --exclude-standard)
elif [[ $# -gt 0 ]]; then
  files=("$@")
else
  while IFS= read -r f; do is_cpp "$f" && files+=("$f"); done < <(git ls-files)
fi
bad=0
for f in "${files[@]}"; do
  [[ -f $f ]] || { echo "check_format: $f: no such file" >&2; exit 2; }
  n=$("$CLANG_FORMAT" --style=file "$f" | diff "$f" - | grep -c '^>' || true)
  if [[ $n -gt 0 ]]; then
    echo "$f: $n lines differ (see: $CLANG_FORMAT --style=file $f | diff $f -)"
    bad=$((bad + 1))
  fi
done
echo "${bad} of ${#files[@]} files differ from .clang-format"
[[ $bad -eq 0 ]]
