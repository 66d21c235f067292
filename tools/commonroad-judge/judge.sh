#!/usr/bin/env bash
# Judge a CommonRoad solution with the official checker (commonroad-drivability-checker's
# valid_solution), in a Python venv this script builds from pinned PyPI wheels.
#
#   tools/commonroad-judge/judge.sh SCENARIO.xml SOLUTION.xml   # exit 0 valid, 1 invalid, 2 error
#   tools/commonroad-judge/judge.sh --rebuild                   # rebuild the venv, then stop
#
# The venv lives in $COMMONROAD_VENV (default: target/commonroad-venv of the workspace).
# commonroad-drivability-checker is installed with --no-deps: it depends on polygon3, which PyPI
# ships only as C source. A stand-in module named `Polygon` takes its place; the checker's
# valid_solution builds its road boundary by triangulation (the `triangle` package) and does not
# call it. The stand-in raises if anything does.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${COMMONROAD_VENV:-$root/target/commonroad-venv}"
python="${PYTHON:-python3}"
# Bump when the pins change, so an old venv is rebuilt.
stamp_text="judge-venv-1"

# The direct pins, then everything they pulled in when these were chosen (Python 3.11, Linux).
pins=(
    commonroad-io==2024.3
    commonroad-vehicle-models==3.0.2
    numpy==2.4.6
    scipy==1.17.1
    shapely==2.2.0
    triangle==20250106
    contourpy==1.3.3 cycler==0.12.1 fonttools==4.69.1 iso3166==3.0.0 kiwisolver==1.5.1
    lxml==6.2.1 matplotlib==3.11.2 networkx==3.6.1 omegaconf==2.4.0 packaging==26.4
    pillow==13.0.0 protobuf==3.20.2 pyparsing==3.3.4 python-dateutil==4.0.0 PyYAML==6.0.5
    rtree==1.4.1 tqdm==4.70.2 tzdata==2026.6
)
checker_pin=commonroad-drivability-checker==2025.4.0

build_venv() {
    echo "judge: building the checker's venv in $venv" >&2
    rm -rf "$venv"
    "$python" -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "${pins[@]}"
    "$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps "$checker_pin"
    local site
    site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
    mkdir -p "$site/Polygon"
    cat > "$site/Polygon/__init__.py" <<'PY'
"""Stand-in for polygon3's `Polygon` (C source only on PyPI); see judge.sh. Any use raises."""


class Polygon:
    def __init__(self, *args, **kwargs):
        raise NotImplementedError("the Polygon stand-in was called: this checker path needs polygon3")
PY
    cat > "$site/Polygon/Utils.py" <<'PY'
"""Stand-in for polygon3's `Polygon.Utils`; any use raises."""


def __getattr__(name):
    raise NotImplementedError(f"Polygon.Utils.{name}: this checker path needs polygon3")
PY
    echo "$stamp_text" > "$venv/.judge-ready"
}

if [[ "${1:-}" == "--rebuild" ]]; then
    build_venv
    exit 0
fi
if [[ $# -ne 2 ]]; then
    sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
fi
if [[ ! -x "$venv/bin/python" || "$(cat "$venv/.judge-ready" 2>/dev/null)" != "$stamp_text" ]]; then
    build_venv || { echo "judge: could not build the venv" >&2; exit 2; }
fi
exec "$venv/bin/python" "$here/judge.py" "$1" "$2"
