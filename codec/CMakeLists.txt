add_library(fathom_codec
  src/wavelet.cpp
  src/wavelet_avx2.cpp
  src/block_codec.cpp
  src/block_decode.cpp
  src/cpu.cpp
  src/crc32c.cpp
  src/fvb_index.cpp
  src/fvb_writer.cpp
  src/fvb_reader.cpp
)
target_include_directories(fathom_codec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_codec PUBLIC fathom_core PRIVATE fathom_warnings ZLIB::ZLIB PkgConfig::DEFLATE)
# Only this file gets an ISA flag; wavelet_inverse_53 calls it after a CPU check. -O2, not the
# release -O3: -O3 unrolls the row passes into code that ran 40 % slower (BENCHMARKS.md).
set_source_files_properties(src/wavelet_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-O2")
