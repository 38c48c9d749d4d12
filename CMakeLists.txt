cmake_minimum_required(VERSION 3.25)
project(hexapodd VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# -O2 rather than CMake's -O3: as fast for this code, and much quicker to compile.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "" FORCE)

option(HEXAPOD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HEXAPOD_BUILD_BENCH "Build the benchmarks (make bench turns this on)" OFF)
option(HEXAPOD_BUILD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
# Each target's sources compiled as one translation unit: the heavy headers (Eigen,
# nlohmann/json, Asio, spdlog, CLI11) are parsed once per target, which halves a
# clean build. Turn it off to check that every file includes what it uses.
option(HEXAPOD_UNITY_BUILD "Compile each target's sources together (faster clean builds)" ON)
set(CMAKE_UNITY_BUILD ${HEXAPOD_UNITY_BUILD})

add_compile_options(-Wall -Wextra)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports -Wrestrict inside libstdc++'s std::string at -O2 (GCC bug 105329).
  add_compile_options(-Wno-restrict)
endif()
if(HEXAPOD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(GTest REQUIRED)
if(HEXAPOD_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

enable_testing()
include(cmake/HexapodTesting.cmake)
include(cmake/HexapodPrecompiledHeaders.cmake)
include(cmake/HexapodAsio.cmake)

# Libraries depend downward only: kinematics <- config <- motion <- devices <- server;
# sim and protocol sit beside them (docs/architecture.md). Every module is part of the
# build: a missing one is an error here, not a library that silently goes unbuilt.
foreach(module kinematics config motion sim protocol devices server clients tools)
  add_subdirectory(${module})
endforeach()

# The daemon's main sits beside the server library it wires to the devices.
# Its build files live apart: build/server/hexapodd is the executable.
add_subdirectory(server/hexapodd ${PROJECT_BINARY_DIR}/hexapodd-build)

add_subdirectory(tests)
if(HEXAPOD_BUILD_BENCH AND NOT HEXAPOD_SANITIZE)
  add_subdirectory(bench)
endif()
# Install rules, the systemd units and the Debian package (packaging/CMakeLists.txt).
add_subdirectory(packaging)
# Every target's precompiled header, once all targets exist (cmake/HexapodPrecompiledHeaders.cmake).
hexapod_precompile_headers()
