# Google Benchmark programs: built with the project, never run by the tests.
foreach(name phantom_bench render_bench)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE fathom_render fathom_core fathom_warnings
                                        benchmark::benchmark)
endforeach()
