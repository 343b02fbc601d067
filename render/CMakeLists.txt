add_library(fathom_render
  src/reference_renderer.cpp
  src/compare.cpp
  src/lod.cpp
  src/lod_select.cpp
  src/lod_occlusion.cpp
  src/block_pool.cpp
  src/interblock.cpp
  src/isa.cpp
  src/fast_renderer.cpp
  src/kernel_tables.cpp
  src/brick_cache.cpp
  src/embree_skip.cpp
  src/ray_kernel_scalar.cpp
  src/ray_kernel_sse42.cpp
  src/ray_kernel_avx2.cpp
  src/ray_kernel_avx512.cpp
)
# Only the per-ISA kernel files get ISA flags (STYLE.md item 4); everything else, and the
# binary as a whole, runs on any x86-64 CPU. The scalar kernels keep the baseline.
set_source_files_properties(src/ray_kernel_sse42.cpp PROPERTIES COMPILE_OPTIONS "-msse4.2")
set_source_files_properties(src/ray_kernel_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(src/ray_kernel_avx512.cpp PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512bw;-mavx512dq;-mavx512vl;-mavx2;-mfma;-Wno-uninitialized;-Wno-maybe-uninitialized")
# (GCC 12 warns inside its own avx512fintrin.h about _mm512_undefined_*; not our code.)
target_include_directories(fathom_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_render PUBLIC fathom_codec fathom_core PRIVATE fathom_warnings xsimd embree)
