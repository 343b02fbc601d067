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
fathom_executable_reads_volumes(fathom)
# The source commit, refreshed at every build (cli/git_commit.cmake), for the report's summary.
add_custom_target(fathom_git_commit
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/git_commit.h
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_commit.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/git_commit.h
  COMMENT "")
add_dependencies(fathom fathom_git_commit)
target_include_directories(fathom PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
