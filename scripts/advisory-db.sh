#!/usr/bin/env bash
# Puts the offline RustSec advisory snapshot (../shared/advisory-db, see its SNAPSHOT.md)
# where cargo-deny looks for its database, as the git repository it insists on, and
# prints that folder (deny.toml's `db-path`). The snapshot itself is read-only; the
# copy is refreshed whenever the snapshot's SNAPSHOT.md changes. Safe to re-run.
set -euo pipefail
cd "$(dirname "$0")/.."
src=${BELLOWS_ADVISORY_SNAPSHOT:-../shared/advisory-db}
root=${BELLOWS_ADVISORY_DB:-/var/tmp/bellows-advisory-db}
# The folder name cargo-deny 0.20 derives from the default database URL.
db="$root/advisory-db-3157b0e258782691"
[ -f "$src/SNAPSHOT.md" ] || { echo "advisory-db: no snapshot at $src" >&2; exit 1; }
if ! cmp -s "$src/SNAPSHOT.md" "$db/SNAPSHOT.md" 2>/dev/null; then
  rm -rf "$db"
  mkdir -p "$root"
  cp -r "$src" "$db"
  chmod -R u+w "$db"
  git -C "$db" init -q
  git -C "$db" -c user.name=bellows -c user.email=ci@bellows.invalid add -A
  # The commit's date is the snapshot's, so cargo-deny ages the database honestly.
  when=$(grep -oE '\([0-9]{4}-[0-9]{2}-[0-9]{2}\)' "$src/SNAPSHOT.md" | head -1 | tr -d '()')
  GIT_AUTHOR_DATE="${when}T00:00:00Z" GIT_COMMITTER_DATE="${when}T00:00:00Z" \
    git -C "$db" -c user.name=bellows -c user.email=ci@bellows.invalid commit -q -m "RustSec snapshot $when"
fi
echo "$root"
