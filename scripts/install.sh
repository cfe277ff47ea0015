#!/usr/bin/env bash
# Install the recorder on a rig PC: the release binary without its debug info (the
# release profile keeps line tables for backtraces, which makes it about 420 MB; the
# installed binary is about 46 MB, its debug info beside it in lib/debug for gdb and
# backtraces), the systemd unit, an example config in /etc/bellows (never over an
# existing one) and the recording docs.
#
#   scripts/install.sh [PREFIX=/usr/local]      as root; DESTDIR=... stages elsewhere
#
# Builds the binary first if it is not there, as the README's test command builds it
# (a plain `cargo build` would build polars again with other features).
set -euo pipefail
cd "$(dirname "$0")/.."
prefix=${1:-/usr/local}
dest=${DESTDIR:-}
bin=${CARGO_TARGET_DIR:-target}/release/bellows
if [ ! -x "$bin" ]; then
  cargo test --workspace --release --no-run --quiet
fi
install -d "$dest$prefix/bin" "$dest$prefix/lib/debug$prefix/bin" "$dest/etc/systemd/system" "$dest/etc/bellows" \
  "$dest$prefix/share/doc/bellows"
debug="$dest$prefix/lib/debug$prefix/bin/bellows.debug"
objcopy --only-keep-debug "$bin" "$debug"
tmp="$dest$prefix/bin/.bellows.new"
objcopy --strip-debug --add-gnu-debuglink="$debug" "$bin" "$tmp"
chmod 755 "$tmp"
mv -f "$tmp" "$dest$prefix/bin/bellows"
sed "s|/usr/local/bin/bellows|$prefix/bin/bellows|; s|/usr/local/share/doc|$prefix/share/doc|" \
  packaging/systemd/bellows-record.service > "$dest/etc/systemd/system/bellows-record.service"
if [ ! -e "$dest/etc/bellows/record.toml" ]; then
  install -m 644 packaging/record.toml "$dest/etc/bellows/record.toml"
fi
install -m 644 docs/RECORDING.md docs/FORMAT.md docs/RELIABILITY.md "$dest$prefix/share/doc/bellows/"
size=$(stat -c %s "$dest$prefix/bin/bellows")
echo "installed $dest$prefix/bin/bellows ($((size / 1000000)) MB), $dest/etc/systemd/system/bellows-record.service, $dest/etc/bellows/record.toml"
if [ -z "$dest" ] && command -v systemctl > /dev/null; then
  systemctl daemon-reload || true
  echo "edit /etc/bellows/record.toml, then: systemctl enable --now bellows-record"
fi
