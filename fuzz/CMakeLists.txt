# The libFuzzer targets, a standalone project apart from the gcc builds:
#   cmake -S fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ && cmake --build build-fuzz -j2
# or simply fuzz/run-bounded.sh, which also runs each target for a bounded time.
# The library sources of protocol/, config/, kinematics/ and sim/ are compiled here
# again with clang, coverage instrumentation and the address and undefined-behaviour
# sanitizers, so that the fuzzer sees into them.
cmake_minimum_required(VERSION 3.25)
project(hexapod_fuzz LANGUAGES CXX)

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "libFuzzer needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# -O1 with line tables: fast enough to fuzz, quick to build, symbolized reports.
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Fuzz)
endif()
set(CMAKE_CXX_FLAGS_FUZZ "-O1 -gline-tables-only")
# Each library compiled as one translation unit, as the main build does: half the build time.
set(CMAKE_UNITY_BUILD ON)

get_filename_component(HEXAPOD_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)

# Every object is instrumented for coverage and both sanitizers; an undefined
# behaviour aborts (a finding), it does not just print.
set(HEXAPOD_FUZZ_SANITIZERS address,undefined)
add_compile_options(-Wall -Wextra -fno-omit-frame-pointer
                    -fsanitize=fuzzer-no-link,${HEXAPOD_FUZZ_SANITIZERS} -fno-sanitize-recover=all)
add_link_options(-fsanitize=${HEXAPOD_FUZZ_SANITIZERS})

# fmt header-only, so that its code is instrumented as well.
set(HEXAPOD_FUZZ_FMT fmt::fmt-header-only)

# The same libraries as the main build, from the same sources and include dirs.
file(GLOB KINEMATICS_SOURCES CONFIGURE_DEPENDS ${HEXAPOD_ROOT}/kinematics/src/*.cpp)
add_library(fuzz_kinematics STATIC ${KINEMATICS_SOURCES})
target_include_directories(fuzz_kinematics PUBLIC ${HEXAPOD_ROOT}/kinematics/include)
target_link_libraries(fuzz_kinematics PUBLIC Eigen3::Eigen ${HEXAPOD_FUZZ_FMT})

file(GLOB CONFIG_SOURCES CONFIGURE_DEPENDS ${HEXAPOD_ROOT}/config/src/*.cpp)
add_library(fuzz_config STATIC ${CONFIG_SOURCES})
target_include_directories(fuzz_config PUBLIC ${HEXAPOD_ROOT}/config/include)
target_link_libraries(fuzz_config PUBLIC fuzz_kinematics nlohmann_json::nlohmann_json)

# The device model (what requests and replies carry), as hexapod_device_model in the
# main build: protocol/ needs it, not the rest of devices/ (drives, motion).
add_library(fuzz_device_model STATIC ${HEXAPOD_ROOT}/devices/src/device.cpp)
target_include_directories(fuzz_device_model PUBLIC ${HEXAPOD_ROOT}/devices/include)
target_link_libraries(fuzz_device_model PUBLIC nlohmann_json::nlohmann_json)

file(GLOB PROTOCOL_SOURCES CONFIGURE_DEPENDS ${HEXAPOD_ROOT}/protocol/src/*.cpp)
add_library(fuzz_protocol STATIC ${PROTOCOL_SOURCES})
target_include_directories(fuzz_protocol PUBLIC ${HEXAPOD_ROOT}/protocol/include)
target_link_libraries(fuzz_protocol PUBLIC fuzz_device_model nlohmann_json::nlohmann_json ${HEXAPOD_FUZZ_FMT})

# The hexapod device's argument parsers (command_args.hpp): JSON to typed requests,
# fed every command argument and written value the JSON fuzz target decodes.
add_library(fuzz_device_args STATIC ${HEXAPOD_ROOT}/devices/src/device_values.cpp
                                    ${HEXAPOD_ROOT}/devices/src/command_args.cpp)
target_include_directories(fuzz_device_args PUBLIC ${HEXAPOD_ROOT}/devices/src ${HEXAPOD_ROOT}/motion/include)
target_link_libraries(fuzz_device_args PUBLIC fuzz_config fuzz_device_model ${HEXAPOD_FUZZ_FMT})

# The emulator without its TCP server and its main.
file(GLOB SIM_SOURCES CONFIGURE_DEPENDS ${HEXAPOD_ROOT}/sim/src/*.cpp)
list(FILTER SIM_SOURCES EXCLUDE REGEX "/(galil_server|galil_sim_main)\\.cpp$")
add_library(fuzz_sim STATIC ${SIM_SOURCES})
target_include_directories(fuzz_sim PUBLIC ${HEXAPOD_ROOT}/sim/include)
target_link_libraries(fuzz_sim PUBLIC fuzz_config fuzz_protocol Threads::Threads)

# The heavy headers are parsed once per library rather than once per source.
target_precompile_headers(fuzz_kinematics PRIVATE <Eigen/Dense> <string> <vector>)
target_precompile_headers(fuzz_config PRIVATE <nlohmann/json.hpp> <Eigen/Dense>)
target_precompile_headers(fuzz_protocol PRIVATE <nlohmann/json.hpp> <fmt/format.h>)
target_precompile_headers(fuzz_sim PRIVATE <nlohmann/json.hpp> <Eigen/Dense> <fmt/format.h>)

# fuzz_target(NAME LIBS...): NAME_fuzz from NAME_fuzz.cpp; its seeds are corpus/NAME/.
function(fuzz_target name)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_include_directories(${name}_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name}_fuzz PRIVATE HEXAPOD_SOURCE_DIR="${HEXAPOD_ROOT}")
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN})
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
endfunction()

fuzz_target(json_request fuzz_protocol fuzz_device_args)
fuzz_target(text_console fuzz_protocol)
fuzz_target(galil_reply fuzz_protocol)
fuzz_target(hexapod_config fuzz_config)
fuzz_target(galil_emulator fuzz_sim)
