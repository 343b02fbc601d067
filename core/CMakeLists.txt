add_library(fathom_core
  src/error.cpp
  src/math.cpp
  src/volume.cpp
  src/volume_io.cpp
  src/volume_headers.cpp
  src/modules.cpp
  src/slice_positions.cpp
  src/nrrd_writer.cpp
  src/parallel.cpp
  src/color.cpp
  src/image.cpp
  src/transfer_function.cpp
  src/camera.cpp
  src/phantom.cpp
  src/phantom_anatomy.cpp
  src/histogram.cpp
  src/isa.cpp
  src/huge_pages.cpp
  src/text_file.cpp
  src/temp_files.cpp
)
target_include_directories(fathom_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_core
  PUBLIC fathom_opt
  PRIVATE fathom_warnings TBB::tbb PNG::PNG ${CMAKE_DL_LIBS} nlohmann_json::nlohmann_json ZLIB::ZLIB)

# OpenImageIO, for EXR, TIFF and reading other formats, is a module that image.cpp loads with
# dlopen on first use (image_oiio_module.cpp says why); PNG goes through libpng in-process.
# Building core builds the module, and core looks for it in this build folder too.
add_library(fathom_image_oiio MODULE src/image_oiio_module.cpp)
target_link_libraries(fathom_image_oiio PRIVATE fathom_opt fathom_warnings PkgConfig::OIIO)
add_dependencies(fathom_core fathom_image_oiio)
target_compile_definitions(fathom_core PRIVATE
  FATHOM_MODULE_BUILD_DIR="$<TARGET_FILE_DIR:fathom_image_oiio>")

# ITK and GDCM, for NRRD, MetaImage, NIfTI and DICOM, are a module too (volume_itk_module.h
# says why), which read_volume loads on first use. It links core in, hides core's symbols and
# exports only its two entry points. It cannot be a dependency of core (it links core), so
# each executable that reads volumes depends on it: fathom_executable_reads_volumes below.
# ITK's headers are slow to compile and leak macros: only its two files see them.
add_library(fathom_volume_itk MODULE src/volume_itk.cpp src/dicom_io.cpp)
target_link_libraries(fathom_volume_itk PRIVATE fathom_core fathom_opt fathom_warnings
                      ${ITK_LIBRARIES} gdcmMSFF gdcmDSED gdcmCommon)
target_include_directories(fathom_volume_itk SYSTEM PRIVATE ${ITK_INCLUDE_DIRS}
                           ${ITKGDCM_INCLUDE_DIRS})
set_target_properties(fathom_volume_itk PROPERTIES CXX_VISIBILITY_PRESET hidden
                      VISIBILITY_INLINES_HIDDEN ON)
target_link_options(fathom_volume_itk PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined)

# Every executable that may read a volume builds the ITK module first.
function(fathom_executable_reads_volumes target)
  add_dependencies(${target} fathom_volume_itk)
endfunction()
