# Google Benchmark programs: built with the project, never run by the tests.
foreach(name phantom_bench render_bench lod_bench lossy_bench fast_render_bench)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE fathom_render fathom_codec fathom_core fathom_warnings
                                        benchmark::benchmark)
  fathom_executable_reads_volumes(${name})
endforeach()

# fathom's lossless codec beside its peers (ANCHORS.md). Each peer is bench-only and optional:
# it is compiled in (FATHOM_HAVE_<PEER>) only when found, and the bench builds without any.
add_executable(codec_bench codec_bench.cpp)
target_link_libraries(codec_bench PRIVATE fathom_codec fathom_core fathom_warnings
                                          benchmark::benchmark)
fathom_executable_reads_volumes(codec_bench)
set(_fathom_peers "")
pkg_check_modules(FATHOM_PEER_ZSTD QUIET IMPORTED_TARGET libzstd)
if(FATHOM_PEER_ZSTD_FOUND)
  target_link_libraries(codec_bench PRIVATE PkgConfig::FATHOM_PEER_ZSTD)
  target_compile_definitions(codec_bench PRIVATE FATHOM_HAVE_ZSTD=1)
  list(APPEND _fathom_peers zstd)
endif()
pkg_check_modules(FATHOM_PEER_CHARLS QUIET IMPORTED_TARGET charls>=2.2)
if(FATHOM_PEER_CHARLS_FOUND)
  target_link_libraries(codec_bench PRIVATE PkgConfig::FATHOM_PEER_CHARLS)
  target_compile_definitions(codec_bench PRIVATE FATHOM_HAVE_CHARLS=1)
  list(APPEND _fathom_peers CharLS)
endif()
pkg_check_modules(FATHOM_PEER_OPENJPEG QUIET IMPORTED_TARGET libopenjp2>=2.3)
if(FATHOM_PEER_OPENJPEG_FOUND)
  target_link_libraries(codec_bench PRIVATE PkgConfig::FATHOM_PEER_OPENJPEG)
  target_compile_definitions(codec_bench PRIVATE FATHOM_HAVE_OPENJPEG=1)
  list(APPEND _fathom_peers OpenJPEG)
endif()
# Debian 12's openjph.pc is empty (no Libs, no Cflags), so OpenJPH is found by hand and
# wrapped in an imported target.
find_library(FATHOM_PEER_OPENJPH_LIBRARY NAMES openjph)
find_path(FATHOM_PEER_OPENJPH_INCLUDE_DIR NAMES openjph/ojph_codestream.h)
if(FATHOM_PEER_OPENJPH_LIBRARY AND FATHOM_PEER_OPENJPH_INCLUDE_DIR)
  add_library(fathom_peer_openjph UNKNOWN IMPORTED)
  set_target_properties(fathom_peer_openjph PROPERTIES
    IMPORTED_LOCATION "${FATHOM_PEER_OPENJPH_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${FATHOM_PEER_OPENJPH_INCLUDE_DIR}")
  target_link_libraries(codec_bench PRIVATE fathom_peer_openjph)
  target_compile_definitions(codec_bench PRIVATE FATHOM_HAVE_OPENJPH=1)
  list(APPEND _fathom_peers OpenJPH)
endif()
message(STATUS "codec_bench peers: ${_fathom_peers}")

# VolPack's shear-warp renderer on fathom's orbit scene (bench/peers/render_peers.py --volpack;
# ANCHORS.md "Rendering"). Optional like the codec peers: built only when Debian's
# libvolpack1-dev is installed.
find_library(FATHOM_PEER_VOLPACK_LIBRARY NAMES volpack)
find_path(FATHOM_PEER_VOLPACK_INCLUDE_DIR NAMES volpack.h)
if(FATHOM_PEER_VOLPACK_LIBRARY AND FATHOM_PEER_VOLPACK_INCLUDE_DIR)
  add_library(fathom_peer_volpack UNKNOWN IMPORTED)
  set_target_properties(fathom_peer_volpack PROPERTIES
    IMPORTED_LOCATION "${FATHOM_PEER_VOLPACK_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${FATHOM_PEER_VOLPACK_INCLUDE_DIR}")
  add_executable(volpack_peer peers/volpack_peer.cpp)
  target_link_libraries(volpack_peer PRIVATE fathom_core fathom_warnings fathom_peer_volpack
                                             CLI11::CLI11 nlohmann_json::nlohmann_json)
  message(STATUS "volpack_peer: built (VolPack found)")
else()
  message(STATUS "volpack_peer: not built (apt-get install libvolpack1-dev)")
endif()
