# The speed-versus-error report behind `fathom bench report` (DESIGN.md: bench/ owns it).
add_library(fathom_report
  src/report_run.cpp
  src/report_write.cpp
  src/report_summary.cpp
  src/report_plots.cpp
)
target_include_directories(fathom_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fathom_report PUBLIC fathom_render fathom_codec fathom_core PRIVATE fathom_warnings)
