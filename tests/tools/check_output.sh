#!/usr/bin/env bash
# Runs a command and checks its exit status and that its output (stdout + stderr) contains text.
# usage: check_output.sh <expect: ok|fail|exit:N> <text that must appear> -- command args...
# (fail: any non-zero status; exit:N: exactly N, e.g. 2 for a usage error)
set -u
expect=$1; text=$2; shift 3
out=$("$@" 2>&1); status=$?
if [ "$expect" = ok ] && [ $status -ne 0 ]; then echo "$out"; echo "expected success, got exit $status"; exit 1; fi
if [ "$expect" = fail ] && [ $status -eq 0 ]; then echo "$out"; echo "expected failure, got exit 0"; exit 1; fi
case $expect in exit:*)
  if [ $status -ne "${expect#exit:}" ]; then echo "$out"; echo "expected exit ${expect#exit:}, got exit $status"; exit 1; fi
esac
if ! grep -qF -- "$text" <<<"$out"; then echo "$out"; echo "output lacks: $text"; exit 1; fi
exit 0
