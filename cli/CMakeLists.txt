add_executable(fathom
  main.cpp
  cmd_info.cpp
  cmd_phantom.cpp
  cmd_render.cpp
  cmd_compare.cpp
  cmd_pack.cpp
  cmd_bench.cpp
  options.cpp
  progress.cpp
  temp_pack.cpp
)
target_link_libraries(fathom PRIVATE fathom_report fathom_render fathom_codec fathom_core fathom_warnings
                                     CLI11::CLI11 nlohmann_json::nlohmann_json)
# The source commit at configure time, for the report's summary ("unknown" outside git).
execute_process(COMMAND git rev-parse --short=12 HEAD
                WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE FATHOM_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET RESULT_VARIABLE _fathom_git_rc)
if(NOT _fathom_git_rc EQUAL 0 OR FATHOM_GIT_COMMIT STREQUAL "")
  set(FATHOM_GIT_COMMIT "unknown")
endif()
set_source_files_properties(cmd_bench.cpp PROPERTIES COMPILE_DEFINITIONS
                            "FATHOM_GIT_COMMIT=\"${FATHOM_GIT_COMMIT}\"")
