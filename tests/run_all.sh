#!/usr/bin/env bash
# The whole wingfit test suite, on a fresh machine: formatting and lints, the Rust unit and
# end-to-end tests, then the Python checks (csaps, the glTF validator, usd-core, Blender, the HTML
# report in headless Chromium) in local venvs and a local npm folder that this script makes.
# Real-data tests read ../shared/data (or $WINGFIT_DATA); under CI=true a missing folder fails.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release -- -D warnings
cargo test --workspace --release

if [[ ! -x .venv/bin/python ]]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
# Debian packages the checks need, installed only where this script may (as root, or with
# password-less sudo); elsewhere it stops with the command to run once.
apt_ensure() {
  local what=$1
  shift
  if dpkg -s "$@" >/dev/null 2>&1; then
    return
  fi
  if [[ $EUID -eq 0 ]]; then
    apt-get update -qq && apt-get install -y -qq "$@" >/dev/null
  elif sudo -n true 2>/dev/null; then
    sudo apt-get update -qq && sudo apt-get install -y -qq "$@" >/dev/null
  else
    echo "$what missing; install them once with:" >&2
    echo "  sudo apt-get install -y $*" >&2
    exit 1
  fi
}
# Blender as a module, one venv per Blender line the add-on is tested on (.venv-blender-LINE from
# tests/python/requirements-blender-LINE.txt), and the system libraries it links.
apt_ensure "Blender's system libraries are" libx11-6 libxrender1 libxfixes3 libxi6 libxkbcommon0 libxext6 libsm6 libgl1 libegl1 libegl-mesa0 libgl1-mesa-dri
# The lines install side by side: each is a download of about 400 MB that the index serves at the
# same pace one at a time or three at once (measured on a fresh venv: one alone 2.6 min, all three
# together 2.0 min).
installs=()
for requirements in tests/python/requirements-blender-*.txt; do
  line=${requirements#tests/python/requirements-blender-}
  venv=.venv-blender-${line%.txt}
  (
    if [[ ! -x $venv/bin/python ]]; then
      python3 -m venv "$venv"
    fi
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$requirements"
  ) &
  installs+=("$!:$venv")
done
for install in "${installs[@]}"; do
  wait "${install%%:*}" || { echo "installing ${install#*:} failed" >&2; exit 1; }
done
# The Khronos glTF validator and playwright-core (npm), pinned in tests/node/package.json.
npm install --prefix tests/node --no-audit --no-fund --no-package-lock --loglevel=error
# Debian's Chromium for the HTML report's browser test (playwright-core drives /usr/bin/chromium;
# it never downloads a browser of its own).
apt_ensure "Chromium is" chromium
WINGFIT_BIN="$PWD/target/release/wingfit" .venv/bin/python -m pytest tests/python -q -rs
