cmake_minimum_required(VERSION 3.25)
project(rod VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(ROD_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ROD_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
option(ROD_BUILD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(ROD_SANITIZE "Build with ASan and UBSan" OFF)
option(ROD_WERROR "Treat warnings in RoD's own code as errors" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Every dependency is a Debian 12 package found through its CMake config (no vendoring).
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenImageIO REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(tl-expected REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
# The farm (proto/, server/, worker/): gRPC 1.51 and Protobuf 3.21 from Debian, SQLite for
# the scheduler's job store.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 of bundle files and blobs (libcrypto, which gRPC links too)

# Our own targets link rod_warnings; generated and third-party code does not.
add_library(rod_warnings INTERFACE)
target_compile_options(rod_warnings INTERFACE -Wall -Wextra $<$<BOOL:${ROD_WERROR}>:-Werror>)
# GCC 12 at -O2/-O3 reports a false -Wrestrict inside libstdc++ for std::string
# concatenation (GCC bug 105329); it says nothing about our code.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(rod_warnings INTERFACE -Wno-restrict)
endif()

if(ROD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(lib)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(worker)
add_subdirectory(client)

if(ROD_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ROD_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(ROD_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
