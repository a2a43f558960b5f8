# Shared by the cases/*.sh wrappers: the binary to run ($bin) and a list helper.
# ASPHODEL names the binary; otherwise `asphodel` on PATH; otherwise this checkout's release
# build, built first if it is missing.
here_lib="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ -n "${ASPHODEL:-}" ]; then
  bin=$ASPHODEL
elif command -v asphodel >/dev/null 2>&1; then
  bin=$(command -v asphodel)
else
  bin="$here_lib/../target/release/asphodel"
  [ -x "$bin" ] || cargo build --release --quiet --manifest-path "$here_lib/../Cargo.toml"
fi
# "a b c" -> "a,b,c"
commas() { echo "$1" | tr -s ' ' ',' | sed 's/^,//; s/,$//'; }
