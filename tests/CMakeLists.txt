include(GoogleTest)
add_executable(fathom_tests
  test_main.cpp
  core/color_test.cpp
  core/image_test.cpp
  core/text_file_test.cpp
  core/transfer_function_test.cpp
  core/phantom_test.cpp
  core/volume_test.cpp
  core/volume_io_test.cpp
  core/header_mutation_test.cpp
  core/dicom_recompress.cpp
  core/slice_positions_test.cpp
  core/camera_test.cpp
  core/data_test.cpp
  core/parallel_test.cpp
  core/huge_pages_test.cpp
  codec/wavelet_test.cpp
  codec/fvb_test.cpp
  render/compare_test.cpp
  render/reference_renderer_test.cpp
  render/lod_test.cpp
  render/lod_significance_test.cpp
  render/interblock_test.cpp
  render/fast_renderer_test.cpp
  render/ray_kernel_test.cpp
  render/ray_traverse_test.cpp
  render/ray_brick_test.cpp
  cli/cli_test.cpp
  bench/report_test.cpp
)
target_include_directories(fathom_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# GDCM for dicom_recompress.cpp only (test data: compressed slices).
set_source_files_properties(core/dicom_recompress.cpp PROPERTIES INCLUDE_DIRECTORIES "${ITKGDCM_INCLUDE_DIRS}")
target_link_libraries(fathom_tests PRIVATE fathom_report fathom_render fathom_codec fathom_core fathom_warnings GTest::gtest PkgConfig::OIIO
                                           nlohmann_json::nlohmann_json gdcmMSFF)
target_compile_definitions(fathom_tests PRIVATE
  FATHOM_EXE="$<TARGET_FILE:fathom>"
  FATHOM_DATA_DIR="${CMAKE_SOURCE_DIR}/../shared/data")
add_dependencies(fathom_tests fathom)
fathom_executable_reads_volumes(fathom_tests)
gtest_discover_tests(fathom_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The per-ISA objects keep their inline code to themselves (see the script).
add_test(NAME Build.IsaObjectsDefineNoSharedWeakSymbols
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/isa_symbols.sh ${CMAKE_NM} ${CMAKE_BINARY_DIR})
