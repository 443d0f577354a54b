#!/bin/sh
# Runs each test program given, with a time limit, and prints one summary
# line "tests: N passed, N failed". Test programs find the binaries under
# test through $RAYFARM_BIN and the repository root as their working
# directory.
passed=0
failed=0
failures=""
for t in "$@"; do
    name=$(basename "$t")
    echo "== $name"
    if timeout 600 "$t"; then
        passed=$((passed + 1))
    else
        failed=$((failed + 1))
        failures="$failures $name"
    fi
done
[ -n "$failures" ] && echo "failed:$failures"
echo "tests: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
