#!/usr/bin/env bash
# Regenerate r4pin/_generated/r4_tree_terms.py (or the file given as $1) from r4pin's URDF:
# set up the build venv if missing, build the generator if its source is newer, trace
# Pinocchio's crba/rnea with CppADCodeGen, translate the C to numba Python. See README.md.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${R4PIN_CODEGEN_BUILD:-$here/.build}"
output="${1:-$repo/r4pin/_generated/r4_tree_terms.py}"
urdf="$repo/urdf/r4_description/urdf/r4.urdf"
source="$here/generate_tree_terms.cpp"
generator="$build/bin/generate_tree_terms"
requirements=("libpinocchio[build]==4.1.0" "cmeel-cppad==20250000.2" "cmeel-cppadcodegen==2.4.3")

step() {  # step NAME COMMAND...: run it and say how long it took
  local name="$1" start=$SECONDS
  shift
  "$@"
  echo "regenerate.sh: $name: $((SECONDS - start)) s" >&2
}

setup_venv() {
  python3 -m venv "$build/venv"
  "$build/venv/bin/pip" install -q --disable-pip-version-check "${requirements[@]}"
  touch "$build/venv/.complete"
}

if [ ! -f "$build/venv/.complete" ]; then
  rm -rf "$build/venv"
  step "build venv (pip install ${requirements[*]})" setup_venv
fi
prefix="$("$build/venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cmeel.prefix"

compile() {
  mkdir -p "$build/bin"
  # the definitions libpinocchio's CMake targets export; plain optimisation (the binary only traces)
  g++ -std=c++17 -O1 -DNDEBUG \
    -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -DPINOCCHIO_WITH_URDFDOM \
    -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 \
    -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0 \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS \
    -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
    -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" \
    "$source" -o "$generator.tmp" \
    -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_parsers -lpinocchio_default -lurdfdom_model -lcppad_lib
  mv "$generator.tmp" "$generator"
}

if [ ! -x "$generator" ] || [ "$source" -nt "$generator" ]; then
  step "build the generator (g++)" compile
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
step "generate (trace crba and rnea)" "$generator" "$urdf" "$work"
step "translate (C to numba Python)" python3 "$here/translate.py" "$work" "$work/out.py"
mkdir -p "$(dirname "$output")"
mv "$work/out.py" "$output"
echo "regenerate.sh: wrote $output ($(wc -l < "$output") lines)" >&2
