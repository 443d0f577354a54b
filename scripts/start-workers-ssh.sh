#!/bin/sh
# scripts/start-workers-ssh.sh - start (or stop) one rayfarm-worker per host over ssh.
#
#   scripts/start-workers-ssh.sh --master tcp://MASTER:5555 node1 node2 user@node3
#   scripts/start-workers-ssh.sh --master tcp://MASTER:5555 --hosts hosts.txt --threads 8
#   scripts/start-workers-ssh.sh --status --hosts hosts.txt
#   scripts/start-workers-ssh.sh --stop --hosts hosts.txt
#
# Each host needs rayfarm-worker installed (`make` there, or copy bin/ of a
# build for the same Debian release) and must reach the master's port. The
# worker runs detached (nohup), logs to ~/.rayfarm/worker-HOST.log and its
# pid goes to ~/.rayfarm/worker-HOST.pid on that host, named by host so a
# home directory shared over NFS works. Starting a host whose worker still
# runs leaves it alone. Hosts are handled in parallel; the exit status is 1
# when any host failed. docs/deploy.md has the whole picture.

set -u

usage() {
    cat <<'EOF'
usage: start-workers-ssh.sh [options] --master ENDPOINT HOST...   start a worker on each host
       start-workers-ssh.sh --status [options] HOST...            is it running?
       start-workers-ssh.sh --stop [options] HOST...              stop them (SIGTERM, then SIGKILL)
options:
  --master ENDPOINT  endpoint the workers connect to, e.g. tcp://10.0.0.1:5555
                     (default $RAYFARM_MASTER)
  --threads N        render threads per worker (default: all cores of each host)
  --bin DIR          directory holding rayfarm-worker on the hosts
                     (default: rayfarm-worker from the remote PATH)
  --hosts FILE       read hosts from FILE too: one per line, '#' starts a comment
  --dir DIR          remote directory for pid and log files (default .rayfarm,
                     relative to the remote home)
  --keys DIR         CURVE key directory on the hosts (sets RAYFARM_KEYS; used
                     once the master runs with --keys)
  --key-name NAME    key pair the workers use (RAYFARM_KEY_NAME; default
                     "worker"); %h stands for the host name, e.g.
                     --key-name workers/%h (rayfarm keygen DIR workers/HOST)
  --ssh CMD          the ssh command (default $RAYFARM_SSH, else
                     "ssh -o BatchMode=yes -o ConnectTimeout=10"); it is run
                     as: CMD HOST REMOTE-COMMAND
  --dry-run          print what would run on each host, run nothing
  -h, --help         this text
EOF
}

die() {
    echo "start-workers-ssh: $*" >&2
    exit 2
}

# q WORD: WORD quoted for a POSIX shell.
q() {
    printf "'%s'" "$(printf '%s' "$1" | sed "s/'/'\\\\''/g")"
}

action=start
master=${RAYFARM_MASTER:-}
threads=""
bindir=""
rdir=.rayfarm
ssh_cmd=${RAYFARM_SSH:-"ssh -o BatchMode=yes -o ConnectTimeout=10"}
dry=0
keys=""
key_name=""
hosts=""

add_host() {
    case "$1" in
    "" | -*) die "bad host name '$1'" ;;
    *[!A-Za-z0-9._@:%-]*) die "bad host name '$1'" ;;
    esac
    hosts="$hosts $1"
}

while [ $# -gt 0 ]; do
    case "$1" in
    -h | --help)
        usage
        exit 0
        ;;
    --master) [ $# -ge 2 ] || die "--master needs a value"; master=$2; shift 2 ;;
    --threads) [ $# -ge 2 ] || die "--threads needs a value"; threads=$2; shift 2 ;;
    --bin) [ $# -ge 2 ] || die "--bin needs a value"; bindir=$2; shift 2 ;;
    --dir) [ $# -ge 2 ] || die "--dir needs a value"; rdir=$2; shift 2 ;;
    --ssh) [ $# -ge 2 ] || die "--ssh needs a value"; ssh_cmd=$2; shift 2 ;;
    --keys) [ $# -ge 2 ] || die "--keys needs a value"; keys=$2; shift 2 ;;
    --key-name) [ $# -ge 2 ] || die "--key-name needs a value"; key_name=$2; shift 2 ;;
    --hosts)
        [ $# -ge 2 ] || die "--hosts needs a file"
        [ -r "$2" ] || die "$2: cannot read"
        for h in $(sed 's/#.*//' "$2"); do
            add_host "$h"
        done
        shift 2
        ;;
    --start) action=start; shift ;;
    --stop) action=stop; shift ;;
    --status) action=status; shift ;;
    --dry-run) dry=1; shift ;;
    --) shift; for h in "$@"; do add_host "$h"; done; break ;;
    -*) usage >&2; die "unknown option '$1'" ;;
    *) add_host "$1"; shift ;;
    esac
done

[ -n "$hosts" ] || { usage >&2; die "no hosts given"; }
if [ "$action" = start ]; then
    [ -n "$master" ] || die "--master ENDPOINT (or RAYFARM_MASTER) is required"
    case "$master" in
    tcp://*:[0-9]*) ;;
    *) die "--master: expected tcp://HOST:PORT, got '$master'" ;;
    esac
    case "$master" in
    tcp://127.* | tcp://localhost:* | tcp://\[::1\]:*)
        echo "start-workers-ssh: warning: $master is a loopback address; remote workers cannot reach it" >&2
        ;;
    esac
    if [ -n "$threads" ]; then
        case "$threads" in
        *[!0-9]* | 0*) die "--threads: expected a positive integer, got '$threads'" ;;
        esac
    fi
fi

worker=rayfarm-worker
[ -n "$bindir" ] && worker=$bindir/rayfarm-worker

# remote_cmd HOST: the shell command run on HOST for $action.
remote_cmd() {
    name=${1#*@}
    pid="$rdir/worker-$name.pid"
    log="$rdir/worker-$name.log"
    common="cd || exit 1; mkdir -p $(q "$rdir") || exit 1; p=\$(cat $(q "$pid") 2>/dev/null); "
    case "$action" in
    start)
        env="RAYFARM_MASTER=$(q "$master")"
        [ -n "$threads" ] && env="$env RAYFARM_THREADS=$(q "$threads")"
        [ -n "$keys" ] && env="$env RAYFARM_KEYS=$(q "$keys")"
        if [ -n "$key_name" ]; then
            kn=$(printf '%s' "$key_name" | sed "s/%h/$(printf '%s' "$name" | sed 's/[&/\\]/\\&/g')/g")
            env="$env RAYFARM_KEY_NAME=$(q "$kn")"
        fi
        printf '%s' "$common" \
            "if [ -n \"\$p\" ] && kill -0 \"\$p\" 2>/dev/null; then echo \"already running, pid \$p\"; exit 0; fi;" \
            " command -v $(q "$worker") >/dev/null 2>&1 || { echo \"$(q "$worker"): not found\"; exit 1; };" \
            " $env nohup $(q "$worker") >>$(q "$log") 2>&1 </dev/null & p=\$!;" \
            " echo \"\$p\" >$(q "$pid"); sleep 1;" \
            " if kill -0 \"\$p\" 2>/dev/null; then echo \"started, pid \$p, log ~/$log\";" \
            " else echo 'exited at once:'; tail -n 5 $(q "$log"); exit 1; fi"
        ;;
    stop)
        printf '%s' "$common" \
            "if [ -z \"\$p\" ] || ! kill -0 \"\$p\" 2>/dev/null; then rm -f $(q "$pid"); echo 'not running'; exit 0; fi;" \
            " kill -TERM \"\$p\"; n=0; while kill -0 \"\$p\" 2>/dev/null && [ \$n -lt 20 ]; do sleep 0.5; n=\$((n+1)); done;" \
            " if kill -0 \"\$p\" 2>/dev/null; then kill -KILL \"\$p\"; echo \"killed pid \$p\"; else echo \"stopped pid \$p\"; fi;" \
            " rm -f $(q "$pid")"
        ;;
    status)
        printf '%s' "$common" \
            "if [ -n \"\$p\" ] && kill -0 \"\$p\" 2>/dev/null; then echo \"running, pid \$p\"; else echo 'not running'; exit 3; fi"
        ;;
    esac
}

tmp=$(mktemp -d) || die "mktemp -d failed"
trap 'rm -rf "$tmp"' EXIT
trap 'exit 1' INT TERM HUP

i=0
for h in $hosts; do
    i=$((i + 1))
    # run by sh whatever the remote login shell is (csh, fish, ...)
    cmd="sh -c $(q "$(remote_cmd "$h")")"
    if [ "$dry" = 1 ]; then
        echo "$h: $ssh_cmd $h $(q "$cmd")"
        continue
    fi
    # ssh reads no stdin (-n is not portable to every CMD: use </dev/null).
    ( $ssh_cmd "$h" "$cmd" </dev/null >"$tmp/$i.out" 2>&1; echo $? >"$tmp/$i.rc" ) &
done
[ "$dry" = 1 ] && exit 0
wait

status=0
i=0
for h in $hosts; do
    i=$((i + 1))
    rc=$(cat "$tmp/$i.rc" 2>/dev/null || echo 255)
    out=$(tr '\n' ' ' <"$tmp/$i.out" 2>/dev/null)
    if [ "$rc" = 0 ]; then
        echo "$h: ${out:-ok}"
    elif [ "$action" = status ] && [ "$rc" = 3 ]; then
        echo "$h: $out"
        status=1
    else
        echo "$h: FAILED (status $rc) $out"
        status=1
    fi
done
exit $status
