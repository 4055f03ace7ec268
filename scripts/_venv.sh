# Sourced by scripts/*: make sure .venv exists and holds the project with its dev extras.
# Installs the pinned, hash-checked versions of requirements.lock (regenerate it with
#   uv pip compile pyproject.toml --extra dev --generate-hashes --python-version 3.11 -o requirements.lock
# after changing a dependency in pyproject.toml, which keeps the ranges), then the project itself.
# Re-installs only when pyproject.toml or the lock changed since the last install.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
py="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $($py --version)" >&2
  "$py" -m venv .venv
fi
stamp=.venv/.phev-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ requirements.lock -nt "$stamp" ]; then
  echo "[setup] installing phev-planner and its dev tools into .venv (first run takes a minute)" >&2
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet --require-hashes -r requirements.lock
  .venv/bin/python -m pip install --quiet --no-deps -e .
  touch "$stamp"
fi
export PATH="$root/.venv/bin:$PATH"
