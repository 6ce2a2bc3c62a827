# Sourced by scripts/env.sh and scripts/bench (from the repository root):
# installs scripts/requirements.txt into .venv and sets PY.
echo "== installing Python packages into .venv"
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/pip install -q --disable-pip-version-check -r scripts/requirements.txt
PY="$(pwd)/.venv/bin/python"
