# tests/support/lib.sh - helpers of the deployment test scripts
# (tests/install.sh, slurm.sh, containers.sh, package.sh; sourced, sh or
# bash). Set test_name before sourcing: step() prints it.
#
#   skip WHY...                 print "skipped: WHY" and exit 77 (tests/run.sh)
#   fail WHY...                 print "FAIL: WHY" on stderr and exit 1
#   step WHAT...                print "== NAME: WHAT (N s)", seconds since sourcing
#   enter_repo                  cd to the repository root; root, bin ($RAYFARM_BIN)
#   wait_for SECONDS WHAT CMD...  run CMD every 0.2 s until it succeeds; after
#                               SECONDS, fail with "WHAT: not within SECONDS s"

lib_t0=$(date +%s)

skip() {
    echo "skipped: $*"
    exit 77
}

fail() {
    echo "FAIL: $*" >&2
    exit 1
}

step() {
    echo "== ${test_name:-test}: $* ($(($(date +%s) - lib_t0)) s)"
}

wait_for() {
    local limit=$1 what=$2 deadline
    shift 2
    deadline=$(($(date +%s) + limit))
    until "$@"; do
        [ "$(date +%s)" -lt "$deadline" ] || fail "$what: not within $limit s"
        sleep 0.2
    done
}

# enter_repo: cd to the repository root (sets root) and set bin to the
# absolute path of $RAYFARM_BIN (default bin); fails unless the three
# programs are built there.
enter_repo() {
    root=$(cd "$(dirname "$0")/.." && pwd)
    cd "$root"
    bin=$(cd "${RAYFARM_BIN:-bin}" 2>/dev/null && pwd) || fail "no ${RAYFARM_BIN:-bin}/: build first (make)"
    for p in rayfarm rayfarm-master rayfarm-worker; do
        [ -x "$bin/$p" ] || fail "no $bin/$p: build first (make)"
    done
}
