cmake_minimum_required(VERSION 3.22)
# C is enabled because ITK's FindHDF5 try-compiles C sources.
project(fathom VERSION 0.1.0 LANGUAGES C CXX)

option(FATHOM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FATHOM_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(FATHOM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Flags live on INTERFACE targets, never in CMAKE_CXX_FLAGS (STYLE.md item 1).
add_library(fathom_warnings INTERFACE)
target_compile_options(fathom_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter)

add_library(fathom_opt INTERFACE)
# No ISA flags here or on any target: only the per-ISA kernel files get them, each through
# set_source_files_properties in its library's CMakeLists.txt.
target_compile_options(fathom_opt INTERFACE -fno-math-errno)
if(FATHOM_SANITIZE)
  # Without variable-location tracking: with it, g++ 12 spends 4-7 minutes on each inlined
  # per-ISA kernel under the sanitizers; reports keep their file:line frames.
  target_compile_options(fathom_opt INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                              -fno-sanitize-recover=undefined
                                              $<$<COMPILE_LANG_AND_ID:CXX,GNU>:-fno-var-tracking-assignments>)
  target_link_options(fathom_opt INTERFACE -fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(ZLIB REQUIRED)
# libdeflate inflates the .fvb block index (zlib streams) 2.3x faster than zlib.
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# Debian 12's OpenImageIOConfig.cmake refers to missing OpenCV paths; pkg-config works.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(PNG REQUIRED)
find_package(ITK REQUIRED COMPONENTS ITKIOImageBase ITKIOGDCM ITKIONIFTI ITKIONRRD ITKIOMeta
             ITKImageIntensity)
find_package(CLI11 REQUIRED)
# xsimd's config needs xtl found first (DESIGN.md, Debian facts).
find_package(xtl REQUIRED)
find_package(xsimd REQUIRED)
find_package(embree 3 REQUIRED)

add_subdirectory(core)
add_subdirectory(codec)
add_subdirectory(render)
add_subdirectory(bench/report)
add_subdirectory(cli)

if(FATHOM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(FATHOM_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
