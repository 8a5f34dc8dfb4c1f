#!/usr/bin/env bash
# Install the optional peer implementations (rodlaw-bench[peers]) that the tests compare
# against live. OpenSeesPy needs Debian's libblas3 and liblapack3. Where they cannot be
# installed the live peer tests are skipped; the committed peer fixtures still run.
set -uo pipefail
venv=${1:-.venv}
if command -v dpkg >/dev/null && ! dpkg -s libblas3 liblapack3 >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        apt-get install -y -q libblas3 liblapack3 >/dev/null \
            || { apt-get update -q >/dev/null && apt-get install -y -q libblas3 liblapack3 >/dev/null; } \
            || echo "warning: could not install libblas3/liblapack3; OpenSeesPy peer tests will skip" >&2
    else
        echo "warning: libblas3/liblapack3 missing and not root; OpenSeesPy peer tests will skip" >&2
    fi
fi
"$venv/bin/uv" pip install --python "$venv/bin/python" --quiet -e "packages/bench[peers]" \
    || echo "warning: could not install the peers extra; live peer tests will skip" >&2
# PyElastica's numba kernels compile on first use and are cached on disk: compile them here,
# once per environment, so that the peer tests do not pay for it.
"$venv/bin/python" -c "import elastica" 2>/dev/null \
    && { "$venv/bin/python" -c "from rodlaw.bench import elastica as p; p.elastica_cantilever(10, t_final=0.05)" >/dev/null \
         || echo "warning: PyElastica warm-up failed; its peer tests compile on first use" >&2; }
exit 0
