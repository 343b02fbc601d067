add_library(fathom_core
  src/error.cpp
  src/math.cpp
  src/volume.cpp
  src/volume_io.cpp
  src/dicom_io.cpp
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
  PRIVATE fathom_warnings TBB::tbb PNG::PNG ${CMAKE_DL_LIBS} nlohmann_json::nlohmann_json ZLIB::ZLIB
          ${ITK_LIBRARIES} gdcmMSFF gdcmDSED gdcmCommon)
# ITK's headers are slow to compile and leak macros: only volume_io.cpp and dicom_io.cpp see
# them.
target_include_directories(fathom_core SYSTEM PRIVATE ${ITK_INCLUDE_DIRS} ${ITKGDCM_INCLUDE_DIRS})

# OpenImageIO, for EXR, TIFF and reading other formats, is a module that image.cpp loads with
# dlopen on first use (image_oiio_module.cpp says why); PNG goes through libpng in-process.
# Building core builds the module, and core looks for it in this build folder too.
add_library(fathom_image_oiio MODULE src/image_oiio_module.cpp)
target_link_libraries(fathom_image_oiio PRIVATE fathom_opt fathom_warnings PkgConfig::OIIO)
add_dependencies(fathom_core fathom_image_oiio)
target_compile_definitions(fathom_core PRIVATE
  FATHOM_MODULE_BUILD_DIR="$<TARGET_FILE_DIR:fathom_image_oiio>")
