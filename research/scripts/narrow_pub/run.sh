#!/bin/sh
# Narrows the library's visibility to what its callers name (issue 34, `pub(crate)` by
# default), from the repository root:
#
#   research/scripts/narrow_pub/run.sh [CLIPPY TARGETS]
#
# 1. privatise.py turns every `pub` item of src/ into `pub(crate)`;
# 2. clippy builds the callers (default: the whole workspace, all targets; the figure "314"
#    of the stop-39 note came from `-p tnvs-cli --lib --bins -p tnvs --examples`);
# 3. restore.py makes `pub` again each definition a privacy error points at (E0603, E0624,
#    private types in public signatures), reexport.py each item a `pub use` re-exports;
# repeated until nothing changes. Then fix by hand what clippy -D warnings finds (items only
# tests use: #[cfg(test)]), the re-exports reexport.py names with `?`, and doc links to
# now-private items. Prints the count each round.
set -e
targets=${*:-"--workspace --all-targets"}
dir=$(dirname "$0")
python3 "$dir/privatise.py" .
for round in 1 2 3 4 5 6 7 8; do
    # shellcheck disable=SC2086
    cargo clippy --release --locked --keep-going --message-format=json $targets 2>/dev/null >target/narrow_pub.json || true
    python3 "$dir/restore.py" "$PWD" target/narrow_pub.json
    python3 "$dir/reexport.py" "$PWD" target/narrow_pub.json
    echo "round $round: $(grep -rE '^\s*pub (fn|struct|enum|trait|type|const|static|mod|use)' src | wc -l) pub declarations"
done
