# Sourced by .ci/run: PostgreSQL from Debian's packages on loopback, a role and a database for
# the multi-worker tuning test, and FWEXP_TEST_POSTGRES_URL naming them. Idempotent and quiet;
# any failure leaves the URL unset (the test then skips, saying why) and CI goes on.
fwexp_start_postgres() {
    local log="${TMPDIR:-/tmp}/fwexp-ci-postgres.log"
    : >"$log"
    if ! command -v pg_ctlcluster >/dev/null 2>&1; then
        { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql; } >>"$log" 2>&1 \
            || { echo "ci: PostgreSQL not installed (apt failed; see $log)"; return 0; }
    fi
    local version
    version=$(ls /usr/lib/postgresql 2>/dev/null | sort -V | tail -n 1)
    [ -n "$version" ] || { echo "ci: no PostgreSQL server under /usr/lib/postgresql"; return 0; }
    if ! pg_lsclusters -h 2>/dev/null | awk '{print $1"/"$2}' | grep -qx "$version/main"; then
        pg_createcluster "$version" main >>"$log" 2>&1 || { echo "ci: pg_createcluster failed (see $log)"; return 0; }
    fi
    # loopback only: the test's workers are local processes
    pg_ctlcluster "$version" main status >/dev/null 2>&1 \
        || pg_ctlcluster "$version" main start -- -o "-c listen_addresses=127.0.0.1" >>"$log" 2>&1 \
        || { echo "ci: PostgreSQL did not start (see $log)"; return 0; }
    local port
    port=$(pg_lsclusters -h | awk -v v="$version" '$1==v && $2=="main" {print $3}')
    local sql="psql -p $port -v ON_ERROR_STOP=1 -qtA"
    su postgres -c "$sql -c \"SELECT 1 FROM pg_roles WHERE rolname='fwexp'\"" 2>>"$log" | grep -q 1 \
        || su postgres -c "$sql -c \"CREATE ROLE fwexp LOGIN PASSWORD 'fwexp'\"" >>"$log" 2>&1 \
        || { echo "ci: cannot create the PostgreSQL role (see $log)"; return 0; }
    su postgres -c "$sql -c \"SELECT 1 FROM pg_database WHERE datname='fwexp_test'\"" 2>>"$log" | grep -q 1 \
        || su postgres -c "createdb -p $port -O fwexp fwexp_test" >>"$log" 2>&1 \
        || { echo "ci: cannot create the PostgreSQL database (see $log)"; return 0; }
    export FWEXP_TEST_POSTGRES_URL="postgresql+psycopg2://fwexp:fwexp@127.0.0.1:$port/fwexp_test"
    echo "ci: PostgreSQL $version on 127.0.0.1:$port (FWEXP_TEST_POSTGRES_URL)"
}
