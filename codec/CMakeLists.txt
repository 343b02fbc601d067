add_library(fathom_codec
  src/wavelet.cpp
  src/block_codec.cpp
  src/block_decode.cpp
  src/fvb_writer.cpp
  src/fvb_reader.cpp
)
target_include_directories(fathom_codec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_codec PUBLIC fathom_core PRIVATE fathom_warnings ZLIB::ZLIB)
