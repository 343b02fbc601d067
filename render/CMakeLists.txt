add_library(fathom_render
  src/reference_renderer.cpp
  src/compare.cpp
  src/lod.cpp
  src/block_pool.cpp
  src/interblock.cpp
)
target_include_directories(fathom_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_render PUBLIC fathom_codec fathom_core PRIVATE fathom_warnings)
