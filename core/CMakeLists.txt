add_library(fathom_core
  src/error.cpp
  src/math.cpp
  src/volume.cpp
  src/volume_io.cpp
  src/nrrd_writer.cpp
  src/parallel.cpp
  src/color.cpp
  src/image.cpp
  src/transfer_function.cpp
  src/camera.cpp
  src/phantom.cpp
  src/histogram.cpp
  src/isa.cpp
  src/text_file.cpp
)
target_include_directories(fathom_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_core
  PUBLIC fathom_opt
  PRIVATE fathom_warnings TBB::tbb PkgConfig::OIIO nlohmann_json::nlohmann_json ZLIB::ZLIB
          ${ITK_LIBRARIES} gdcmMSFF gdcmDSED gdcmCommon)
# ITK's headers are slow to compile and leak macros: only volume_io.cpp sees them.
target_include_directories(fathom_core SYSTEM PRIVATE ${ITK_INCLUDE_DIRS} ${ITKGDCM_INCLUDE_DIRS})
