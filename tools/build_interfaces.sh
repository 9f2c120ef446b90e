#!/usr/bin/env bash
# Builds the ROS 2 interface packages of interfaces/ (tf2_msgs, control_msgs: not on the package
# registries) into a virtual environment with the rosidl generators from requirements.txt, for
# each package that the environment's Python cannot import already (on a full ROS 2 install the
# system's packages are used and nothing is built). See interfaces/README.md.
#   tools/build_interfaces.sh VENV            build what is missing or out of date
#   tools/build_interfaces.sh --check VENV    exit 0 if nothing is to be done (the stamp only)
# The packages install into VENV itself (VENV/lib, VENV/lib/pythonX.Y/site-packages, VENV/share),
# where the PyPI wheels are: VENV/lib is on the library path of the venv's Python, and
# AMENT_PREFIX_PATH=VENV finds the shares. Builds are kept in VENV/interfaces-build (their
# install_manifest.txt says what a rebuild removes first).
set -euo pipefail
check_only=0
if [ "${1:-}" = "--check" ]; then check_only=1; shift; fi
if [ $# -ne 1 ] || [ ! -x "$1/bin/python" ]; then
  echo "usage: $0 [--check] VENV (a virtual environment with the requirements installed)" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$(cd "$1" && pwd)"
python="$venv/bin/python"
stamp="$venv/.snake_head_interfaces_stamp"
build_root="$venv/interfaces-build"
packages=(tf2_msgs control_msgs)

# the stamp: the sources (not the notes), this script, and the PYTHONPATH under which the system's
# packages were looked for (sourcing a ROS 2 install changes it, and the question is asked again)
want="$(cd "$root" && { find interfaces -type f ! -name '*.md' | LC_ALL=C sort | xargs sha256sum
  sha256sum tools/build_interfaces.sh; echo "PYTHONPATH=${PYTHONPATH:-}"; } | sha256sum | cut -c1-16)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
[ "$check_only" = 1 ] && exit 1
# one build at a time: a second ./dev started meanwhile waits for the first and then finds the
# stamp written (two builds at once removed each other's installed files)
exec 9>"$venv/.snake_head_interfaces_lock"
flock 9
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi

# which packages does the venv's Python import from somewhere else than an earlier build of ours?
probe() {  # probe PKG: 0 if PKG's types import from outside VENV
  "$python" - "$1" "$venv" <<'EOF'
import importlib, os, sys
pkg, venv = sys.argv[1], os.path.realpath(sys.argv[2])
needs = {"tf2_msgs": ["tf2_msgs.msg:TFMessage"],
         "control_msgs": ["control_msgs.action:FollowJointTrajectory", "control_msgs.msg:JointTolerance"]}
try:
    for need in needs[pkg]:
        module, name = need.split(":")
        getattr(importlib.import_module(module), name)
except Exception:
    sys.exit(1)
where = os.path.realpath(importlib.import_module(pkg).__file__)
if where.startswith(venv + os.sep):
    sys.exit(1)
print(f"{pkg}: imports from {os.path.dirname(where)}, not built")
EOF
}

export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$venv/bin:$PATH"
jobs="$(nproc 2>/dev/null || echo 2)"
for pkg in "${packages[@]}"; do
  if probe "$pkg"; then continue; fi
  build="$build_root/$pkg"
  start=$SECONDS
  # an earlier build: the files it installed go (this one may not install them all), and so does
  # its folder (its cache names the sources it was configured from, maybe another checkout)
  if [ -f "$build/install_manifest.txt" ]; then
    xargs -d '\n' rm -f < "$build/install_manifest.txt"
  fi
  rm -rf "$build"
  echo "$pkg: configure" >&2
  # no CMAKE_BUILD_TYPE: the generated code compiled without optimisation, about 30 % less compiler
  # time than Release; the wheels' libraries it links to are optimised
  cmake -S "$root/interfaces/$pkg" -B "$build" \
    -DCMAKE_INSTALL_PREFIX="$venv" -DCMAKE_PREFIX_PATH="$venv" \
    -DPython3_EXECUTABLE="$python" -DBUILD_TESTING=OFF \
    -DCMAKE_PROJECT_INCLUDE="$root/interfaces/cmake/wheel_include_dirs.cmake"
  echo "$pkg: build ($jobs jobs)" >&2
  cmake --build "$build" -j "$jobs"
  cmake --install "$build"
  echo "$pkg: built and installed into $venv in $((SECONDS - start)) s" >&2
  if ! probe_out="$("$python" -c "import $pkg" 2>&1)"; then
    echo "$pkg: built, but does not import: $probe_out" >&2
    exit 1
  fi
done
echo "$want" > "$stamp"
