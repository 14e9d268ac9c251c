#!/bin/sh
# The shared library exports the ifpm_ namespace and nothing else (hidden visibility plus a
# version script); the version node IFPM_0 itself is listed by nm as an absolute symbol.
set -eu
library=$1
symbols=$(nm -D --defined-only "$library" | awk '{print $NF}' | sed 's/@.*//')
[ -n "$symbols" ] || { echo "check_symbols: no symbols read from $library"; exit 1; }
bad=$(printf '%s\n' "$symbols" | grep -v -e '^ifpm_' -e '^IFPM_0$' || true)
if [ -n "$bad" ]; then
  echo "check_symbols: exported outside ifpm_:"; printf '%s\n' "$bad"; exit 1
fi
printf '%s\n' "$symbols" | grep -q '^ifpm_approx_apply$' || { echo "check_symbols: ifpm_approx_apply missing"; exit 1; }
echo "check_symbols: $(printf '%s\n' "$symbols" | grep -c '^ifpm_') symbols, all ifpm_"
