add_executable(fathom
  main.cpp
  cmd_info.cpp
  cmd_phantom.cpp
  cmd_render.cpp
  cmd_compare.cpp
  cmd_pack.cpp
  options.cpp
  progress.cpp
)
target_link_libraries(fathom PRIVATE fathom_render fathom_codec fathom_core fathom_warnings CLI11::CLI11
                                     nlohmann_json::nlohmann_json)
