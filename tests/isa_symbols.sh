#!/bin/sh
# The objects compiled whole under one ISA's flags (render's ray_kernel_{sse42,avx2,avx512},
# codec's wavelet_avx2) must not define a weak symbol outside that ISA's namespace: the linker
# keeps one copy of each weak symbol for the whole program, so an inline function or template
# emitted there could be the copy that the scalar path then runs on a CPU without that ISA.
# xsimd's code is templated on the architecture, so its symbols are distinct per ISA.
# Usage: isa_symbols.sh NM BUILD_DIR
set -eu
nm_tool=$1
build=$2
checked=0
status=0
for spec in ray_kernel_sse42:sse42 ray_kernel_avx2:avx2 ray_kernel_avx512:avx512 wavelet_avx2:avx2; do
    file=${spec%%:*}
    isa=${spec##*:}
    for obj in $(find "$build" -name "$file.cpp.o"); do
        checked=$((checked + 1))
        stray=$("$nm_tool" -C "$obj" | grep -E ' [WVu] ' |
            grep -v -e "fathom::detail::$isa::" -e 'xsimd::' -e '__gxx_personality_v0' || true)
        if [ -n "$stray" ]; then
            echo "$obj defines weak symbols outside fathom::detail::$isa:"
            echo "$stray"
            status=1
        fi
    done
done
if [ "$checked" -lt 4 ]; then
    echo "found $checked of the 4 ISA objects under $build: is this the build folder?"
    exit 1
fi
[ "$status" -eq 0 ] && echo "$checked ISA objects keep their inline code in their namespaces"
exit $status
