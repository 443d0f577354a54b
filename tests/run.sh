#!/bin/sh
# Runs each test program given, with a time limit, and prints one summary
# line "tests: N passed, N failed, N skipped" (CI reads it). Test programs
# find the binaries under test through $RAYFARM_BIN and the repository
# root as their working directory.
#
# Exit status of a test program: 0 passed; 77 skipped - it could not check
# what it exists for here (not root, a tool missing...) and has printed
# why (the automake convention; tests/support/skip.h); anything else,
# including the timeout's 124, failed. The script fails when one failed.
passed=0
failed=0
skipped=0
failures=""
skips=""
for t in "$@"; do
    name=$(basename "$t")
    echo "== $name"
    rc=0
    timeout 600 "$t" || rc=$?
    case $rc in
    0) passed=$((passed + 1)) ;;
    77)
        skipped=$((skipped + 1))
        skips="$skips $name"
        ;;
    *)
        failed=$((failed + 1))
        failures="$failures $name"
        ;;
    esac
done
[ -n "$skips" ] && echo "skipped:$skips"
[ -n "$failures" ] && echo "failed:$failures"
echo "tests: $passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
