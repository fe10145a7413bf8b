#!/usr/bin/env bash
# The long fuzz run of every reader (tests/fuzz_readers.rs): WINGFIT_FUZZ_CASES cases per
# reader (default one million), one test at a time, with a line of figures per reader. A panicking input is kept under
# target/fuzz-crashes/READER/; copy it to tests/fuzz/crashes/READER/ to keep it as a regression.
set -euo pipefail
cd "$(dirname "$0")/.."
export WINGFIT_FUZZ_CASES="${WINGFIT_FUZZ_CASES:-1000000}"
cargo test --release --test fuzz_readers -- --nocapture --test-threads=1 2>&1 | grep -oE 'fuzz .*|test result.*|panicked.*|FAILED.*'
