#!/usr/bin/env bash
# The Python package (python/): a virtual environment with maturin and the test extras
# from PyPI, the extension built by maturin in the dev profile (the workspace's dev
# profile optimises every crate, so the build reuses what `cargo test --workspace` just
# compiled in target/debug instead of building the planners a second time in release),
# then the pytest suite. Run from the repository root, after the cargo tests.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Python package (maturin build in the dev profile, pytest)"
start=$(date +%s)
python=${PYTHON:-python3}
venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q "maturin>=1.16,<2"

wheels=target/python-wheels
rm -rf "$wheels"
# PATH: maturin finds the venv's interpreter (and pyo3 builds for it).
PATH="$PWD/$venv/bin:$PATH" VIRTUAL_ENV="$PWD/$venv" \
    maturin build --manifest-path python/Cargo.toml --profile dev --interpreter "$venv/bin/python" --out "$wheels"
wheel=$(ls "$wheels"/moons_fps-*.whl)
# The test extras once; the freshly built wheel over whatever build was installed before.
"$venv/bin/python" -m pip install -q "${wheel}[test]"
"$venv/bin/python" -m pip install -q --force-reinstall --no-deps "$wheel"
built=$(date +%s)

# The installed package, not the source folder: run from the tests' own directory.
(cd python/tests && "../../$venv/bin/python" -m pytest -q -p no:cacheprovider)
echo "python: build and install $((built - start)) s, tests $(($(date +%s) - built)) s"
